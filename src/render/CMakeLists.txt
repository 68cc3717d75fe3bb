danceformer_add_stage(render DEPS base motion)
