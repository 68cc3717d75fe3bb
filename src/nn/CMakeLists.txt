# The DanTrans networks as LibTorch modules (training), the model file <-> modules, the bench.
danceformer_add_stage(nn DEPS model TORCH)
