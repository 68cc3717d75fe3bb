danceformer_add_stage(train DEPS model io eval data TORCH)
