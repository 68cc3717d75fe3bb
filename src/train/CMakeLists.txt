danceformer_add_stage(train DEPS nn data TORCH)
# c10d's Gloo process group: the class is in libtorch_cpu, its inline parts use libgloo
# (Debian: libgloo-dev).
find_library(danceformer_gloo_lib gloo)
if(danceformer_gloo_lib)
  target_link_libraries(danceformer_train PUBLIC ${danceformer_gloo_lib})
endif()
