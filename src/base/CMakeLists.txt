danceformer_add_stage(base)
