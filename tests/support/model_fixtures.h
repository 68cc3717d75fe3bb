// Tiny model configs shared by tests/model (Torch-free) and tests/nn (LibTorch). Header-only:
// the test binaries that include it link danceformer::model.
#pragma once

#include "model/config.h"

namespace df::test {

// The "tiny" network of `task` with the given variant and mask, without dropout.
inline model::NetConfig tiny_net(model::Task task, model::Variant v = model::Variant::kKpm,
                                 model::Attention a = model::Attention::kLearned) {
  model::NetConfig c = model::default_net_config(task, "tiny");
  c.variant = v;
  c.attention = a;
  c.dropout = 0;
  return c;
}

// Two tiny stages with non-trivial feature statistics.
inline model::ModelConfig tiny_model_config() {
  model::ModelConfig m;
  m.stage1 = tiny_net(model::Task::kKeyPoses);
  m.stage2 = tiny_net(model::Task::kCurves);
  m.stats1.mean.assign(53, 0.1f);
  m.stats1.std.assign(53, 2.0f);
  m.stats2.mean.assign(53, -0.2f);
  m.stats2.std.assign(53, 0.5f);
  m.notes = "unit test";
  return m;
}

}  // namespace df::test
