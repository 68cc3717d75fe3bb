danceformer_add_stage(data DEPS base motion audio curves io model render)
