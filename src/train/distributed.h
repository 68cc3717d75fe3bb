// Data-parallel plumbing over torch.distributed's c10d (docs/DESIGN.md §8): a process group from the
// launcher's environment (RANK, WORLD_SIZE, MASTER_ADDR, MASTER_PORT), bucketed gradient
// averaging and broadcasts. World size 1 (or no RANK / WORLD_SIZE) needs no process group.
// Backend: Gloo (CPU tensors). The rendezvous is a c10d TCPStore served by rank 0.
#pragma once

#include <ATen/ATen.h>

#include <cstddef>
#include <memory>
#include <string>
#include <vector>

namespace df::train {

class Communicator {
 public:
  // Reads the environment; throws usage_error on malformed variables, model_error when the
  // process group cannot be formed (timeout_s for the rendezvous).
  static std::unique_ptr<Communicator> from_environment(double timeout_s = 120);
  ~Communicator();

  int rank() const { return rank_; }
  int world_size() const { return world_; }

  // Replaces each tensor by the mean over the ranks. Tensors are flattened into buckets of at
  // most bucket_bytes (float32), one allreduce per bucket. Undefined tensors are skipped
  // (callers pass zeros where a rank has no gradient, so that every rank sends the same layout).
  void allreduce_mean(const std::vector<at::Tensor>& tensors,
                      std::size_t bucket_bytes = std::size_t{25} << 20);
  // Copies rank root's values into every rank's tensors (bucketed like allreduce_mean).
  void broadcast(const std::vector<at::Tensor>& tensors, int root = 0,
                 std::size_t bucket_bytes = std::size_t{25} << 20);
  void barrier();

 private:
  Communicator() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  int rank_ = 0, world_ = 1;
};

}  // namespace df::train
