#include "train/distributed.h"

// Debian's LibTorch is built with Gloo; the header hides the class unless this is defined.
#ifndef USE_C10D_GLOO
#define USE_C10D_GLOO 1
#endif
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include <chrono>
#include <cstdlib>
#include <functional>

#include "base/error.h"

namespace df::train {

struct Communicator::Impl {
  c10::intrusive_ptr<c10d::Store> store;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> pg;
};

namespace {

long env_int(const char* name, long fallback, long lo, long hi) {
  const char* v = std::getenv(name);
  if (!v || !*v) return fallback;
  char* end = nullptr;
  const long x = std::strtol(v, &end, 10);
  if (*end != '\0' || x < lo || x > hi)
    throw usage_error("environment variable ", name, "='", v, "' must be an integer in [", lo, ", ", hi, "]");
  return x;
}

// Visits `tensors` in buckets of at most bucket_bytes of float32 values: flat is the bucket's
// concatenation; after fn(flat) the values are copied back.
void for_buckets(const std::vector<at::Tensor>& tensors, std::size_t bucket_bytes,
                 const std::function<void(at::Tensor&)>& fn) {
  std::vector<at::Tensor> group;
  std::size_t bytes = 0;
  auto flush = [&] {
    if (group.empty()) return;
    std::vector<at::Tensor> flat_parts;
    flat_parts.reserve(group.size());
    for (const auto& t : group) flat_parts.push_back(t.detach().to(at::kFloat).reshape({-1}));
    at::Tensor flat = at::cat(flat_parts);
    fn(flat);
    int64_t off = 0;
    for (auto& t : group) {
      const int64_t n = t.numel();
      at::NoGradGuard ng;
      t.detach().copy_(flat.narrow(0, off, n).view(t.sizes()));
      off += n;
    }
    group.clear();
    bytes = 0;
  };
  for (const auto& t : tensors) {
    if (!t.defined() || t.numel() == 0) continue;
    const std::size_t b = static_cast<std::size_t>(t.numel()) * sizeof(float);
    if (!group.empty() && bytes + b > bucket_bytes) flush();
    group.push_back(t);
    bytes += b;
  }
  flush();
}

}  // namespace

Communicator::~Communicator() = default;

std::unique_ptr<Communicator> Communicator::from_environment(double timeout_s) {
  std::unique_ptr<Communicator> c(new Communicator());
  c->impl_ = std::make_unique<Impl>();
  c->world_ = static_cast<int>(env_int("WORLD_SIZE", 1, 1, 4096));
  c->rank_ = static_cast<int>(env_int("RANK", 0, 0, c->world_ - 1));
  if (c->world_ == 1) return c;
  const char* addr_env = std::getenv("MASTER_ADDR");
  const std::string addr = addr_env && *addr_env ? addr_env : "127.0.0.1";
  const auto port = static_cast<std::uint16_t>(env_int("MASTER_PORT", 29500, 1, 65535));
  try {
    const auto timeout = std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000));
    c10d::TCPStoreOptions so;
    so.port = port;
    so.isServer = c->rank_ == 0;
    so.numWorkers = static_cast<std::size_t>(c->world_);
    so.waitWorkers = true;
    so.timeout = timeout;
    c->impl_->store = c10::make_intrusive<c10d::TCPStore>(addr, so);
    // Collective timeout: generous, rank 0 validates while the others wait.
    auto opts = c10d::ProcessGroupGloo::Options::create(std::chrono::minutes(30));
    const char* ifname = std::getenv("GLOO_SOCKET_IFNAME");
    if (ifname && *ifname)
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(ifname));
    else if (addr == "127.0.0.1" || addr == "localhost")
      opts->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    else
      opts->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    opts->threads = 2;
    c->impl_->pg = c10::make_intrusive<c10d::ProcessGroupGloo>(c->impl_->store, c->rank_, c->world_, opts);
  } catch (const df::Error&) {
    throw;
  } catch (const std::exception& e) {
    throw model_error("process group (rank ", c->rank_, " of ", c->world_, ", master ", addr, ":", port,
                      "): ", e.what());
  }
  return c;
}

void Communicator::allreduce_mean(const std::vector<at::Tensor>& tensors, std::size_t bucket_bytes) {
  if (world_ == 1) return;
  for_buckets(tensors, bucket_bytes, [&](at::Tensor& flat) {
    std::vector<at::Tensor> v{flat};
    impl_->pg->allreduce(v)->wait();
    flat.div_(static_cast<double>(world_));
  });
}

void Communicator::broadcast(const std::vector<at::Tensor>& tensors, int root, std::size_t bucket_bytes) {
  if (world_ == 1) return;
  for_buckets(tensors, bucket_bytes, [&](at::Tensor& flat) {
    std::vector<at::Tensor> v{flat};
    c10d::BroadcastOptions o;
    o.rootRank = root;
    impl_->pg->broadcast(v, o)->wait();
  });
}

void Communicator::barrier() {
  if (world_ == 1) return;
  at::Tensor t = at::zeros({1});
  std::vector<at::Tensor> v{t};
  impl_->pg->allreduce(v)->wait();
}

}  // namespace df::train
