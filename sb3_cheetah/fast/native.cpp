// FastUpdate.step (sb3_cheetah/fast/update.py) as one C++ call: the same ATen ops on the same tensors in the same
// order, so the same floats, without the Python interpreter between the ~90 ops of an update (at batch 32 that
// interpreter time is a sixth of the update). sb3_cheetah/fast/native.py compiles it on first use; the Python
// update in update.py and mlp.py is the reference and the fallback, and tests/test_fast.py checks the two agree
// to the bit.
#include <torch/extension.h>

#include <vector>

using at::Tensor;
using Tensors = std::vector<Tensor>;

// One MLP as mlp.MLP holds it: W^T and b per linear layer, their gradients (undefined for a target network), and
// per hidden layer an optional LayerNorm (gain empty: none).
struct Net {
  Tensors weights_t, biases, weight_grads_t, bias_grads;
  Tensors gains, shifts, gain_grads, shift_grads;
  std::vector<double> eps;
  bool tanh;
};

// Python hands an empty tensor where mlp.MLP has None (no LayerNorm, a target network's gradients).
static bool present(const Tensor& t) { return t.defined() && t.numel() > 0; }

struct Saved {
  Tensors inputs;                   // input of each linear layer
  Tensors normalized, means, rstds; // per hidden layer with a LayerNorm (else undefined)
};

static Tensor forward(const Net& net, Tensor x, Saved* saved) {
  if (saved) saved->inputs.push_back(x);
  const size_t hidden = net.weights_t.size() - 1;
  for (size_t i = 0; i < hidden; ++i) {
    if (present(net.gains[i])) {
      Tensor z = at::addmm(net.biases[i], x, net.weights_t[i]);
      auto [y, mean, rstd] = at::native_layer_norm(z, {z.size(1)}, net.gains[i], net.shifts[i], net.eps[i]);
      x = y.relu_();
      if (saved) saved->normalized.push_back(z), saved->means.push_back(mean), saved->rstds.push_back(rstd);
    } else {
      x = at::addmm(net.biases[i], x, net.weights_t[i]).relu_();
      if (saved) saved->normalized.emplace_back(), saved->means.emplace_back(), saved->rstds.emplace_back();
    }
    if (saved) saved->inputs.push_back(x);
  }
  Tensor out = at::addmm(net.biases[hidden], x, net.weights_t[hidden]);
  return net.tanh ? out.tanh_() : out;
}

// mlp.MLP.backward: weight and bias gradients written into the flat gradient when param_grads; the gradient
// w.r.t. the input rows from row_start on when row_start >= 0 (else the input-side product is skipped).
static Tensor backward(const Net& net, Tensor dz, const Saved& saved, bool param_grads, int64_t row_start) {
  for (int64_t i = static_cast<int64_t>(net.weights_t.size()) - 1; i >= 0; --i) {
    if (param_grads) {
      Tensor weight_grad = net.weight_grads_t[i], bias_grad = net.bias_grads[i];
      at::mm_out(weight_grad, saved.inputs[i].t(), dz);
      at::sum_out(bias_grad, dz, {0});
    }
    if (i == 0) return row_start < 0 ? Tensor() : dz.mm(net.weights_t[0].slice(0, row_start).t());
    dz = at::threshold_backward(dz.mm(net.weights_t[i].t()), saved.inputs[i], 0.0);
    const int64_t h = i - 1;
    if (present(net.gains[h])) {
      const bool write = param_grads && present(net.gain_grads[h]) && present(net.shift_grads[h]);
      auto [d_in, d_gain, d_shift] = at::native_layer_norm_backward(
          dz, saved.normalized[h], {dz.size(1)}, saved.means[h], saved.rstds[h], net.gains[h], net.shifts[h],
          {true, write, write});
      if (write) net.gain_grads[h].copy_(d_gain), net.shift_grads[h].copy_(d_shift);
      dz = d_in;
    }
  }
  return Tensor();
}

// flat.OptimizerStep's direct fused Adam: state = [param, grad, exp_avg, exp_avg_sq, step];
// hyper = [lr, beta1, beta2, weight_decay, eps].
static void adam(const Tensors& s, const std::vector<double>& hyper) {
  s[4].add_(1);
  at::_fused_adam_({s[0]}, {s[1]}, {s[2]}, {s[3]}, {}, {s[4]}, hyper[0], hyper[1], hyper[2], hyper[3], hyper[4],
                   /*amsgrad=*/false, /*maximize=*/false, std::nullopt, std::nullopt);
}

struct Update {
  Net mu, mu_target, q, q_target;
  Tensor online, target;
  int64_t action_row;

  // update.FastUpdate.step; batch = [s, a, r, s', 1 - d]; stats = [Q(s, μ(s)) sum, TD error² sum, Q(s, a) sum,
  // the actor loss's gradient -1/batch].
  void step(const Tensors& batch, double gamma, double tau, const Tensors& critic_state,
            const std::vector<double>& critic_hyper, const Tensors& actor_state,
            const std::vector<double>& actor_hyper, const Tensors& stats) {
    const Tensor &obs = batch[0], &actions = batch[1], &rewards = batch[2], &next_obs = batch[3],
                 &not_done = batch[4];
    // Critic, eq. (4).
    Tensor next_actions = forward(mu_target, next_obs, nullptr);
    Tensor next_q = forward(q_target, at::cat({next_obs, next_actions}, 1), nullptr);
    Tensor target_q = at::addcmul(rewards, not_done, next_q, gamma);
    Saved q_saved;
    Tensor q_value = forward(q, at::cat({obs, actions}, 1), &q_saved);
    Tensor error = q_value.sub(target_q);
    backward(q, error.mul(2.0 / static_cast<double>(obs.size(0))), q_saved, true, -1);
    adam(critic_state, critic_hyper);
    // Actor, eq. (5), with the critic just updated.
    Saved mu_saved, q_pi_saved;
    Tensor pi = forward(mu, obs, &mu_saved);
    Tensor q_pi = forward(q, at::cat({obs, pi}, 1), &q_pi_saved);
    Tensor d_actions = backward(q, stats[3], q_pi_saved, false, action_row);
    backward(mu, at::tanh_backward(d_actions, pi), mu_saved, true, -1);
    adam(actor_state, actor_hyper);
    // Targets, eq. (11).
    target.lerp_(online, tau);
    stats[0].add_(q_pi);
    stats[1].addcmul_(error, error);
    stats[2].add_(q_value);
  }
};

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  pybind11::class_<Net>(m, "Net")
      .def(pybind11::init<Tensors, Tensors, Tensors, Tensors, Tensors, Tensors, Tensors, Tensors,
                          std::vector<double>, bool>());
  pybind11::class_<Update>(m, "Update")
      .def(pybind11::init<Net, Net, Net, Net, Tensor, Tensor, int64_t>())
      .def("step", &Update::step);
}
