danceformer_add_stage(curves DEPS base motion)
