danceformer_add_stage(cleanup DEPS motion curves)
