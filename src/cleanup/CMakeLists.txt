danceformer_add_stage(cleanup DEPS base motion)
