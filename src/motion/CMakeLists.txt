danceformer_add_stage(motion DEPS base)
