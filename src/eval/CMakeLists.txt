danceformer_add_stage(eval DEPS base motion)
