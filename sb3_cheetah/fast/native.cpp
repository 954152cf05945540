// FastUpdate.step (sb3_cheetah/fast/update.py) as one C++ call: the same ATen ops on the same tensors in the same
// order, so the same floats, without the Python interpreter between the ~90 ops of an update (at batch 32 that
// interpreter time is a sixth of the update). On two threads (Update::step_two_threads) each op still runs whole
// on one thread, so the floats are again the same; only independent ops run side by side. sb3_cheetah/fast/native.py
// compiles it on first use; the Python update in update.py and mlp.py is the reference and the fallback, and
// tests/test_fast.py checks that all agree to the bit.
#include <ATen/core/dispatch/Dispatcher.h>
#include <torch/extension.h>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>
#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#define CPU_RELAX() _mm_pause()
#define HAS_MXCSR 1
#else
#define CPU_RELAX() std::this_thread::yield()
#define HAS_MXCSR 0
#endif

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

// oneDNN's linear + bias + ReLU (mkldnn::_linear_pointwise, private.LINEAR_RELU in Python), which mlp.MLP uses for
// a hidden layer without LayerNorm from mlp.ONEDNN_MIN_BATCH rows up: called through the dispatcher, as Python
// calls it, so the same kernel on the same tensors.
static Tensor linear_relu(const Tensor& x, const Tensor& w_t, const Tensor& b) {
  static const c10::OperatorHandle op = c10::Dispatcher::singleton().findSchemaOrThrow("mkldnn::_linear_pointwise", "");
  torch::jit::Stack stack{x, w_t.t(), b, std::string("relu"), c10::List<std::optional<c10::Scalar>>(), std::string()};
  op.callBoxed(&stack);
  return stack[0].toTensor();
}

struct Saved {
  Tensors inputs;                   // input of each linear layer
  Tensors normalized, means, rstds; // per hidden layer with a LayerNorm (else undefined)
};

// mlp.MLP.forward; `fused`: oneDNN's linear + ReLU for the hidden layers without LayerNorm (see linear_relu).
static Tensor forward(const Net& net, Tensor x, Saved* saved, bool fused) {
  if (saved) saved->inputs.push_back(x);
  const size_t hidden = net.weights_t.size() - 1;
  for (size_t i = 0; i < hidden; ++i) {
    if (present(net.gains[i])) {
      Tensor z = at::addmm(net.biases[i], x, net.weights_t[i]);
      auto [y, mean, rstd] = at::native_layer_norm(z, {z.size(1)}, net.gains[i], net.shifts[i], net.eps[i]);
      x = y.relu_();
      if (saved) saved->normalized.push_back(z), saved->means.push_back(mean), saved->rstds.push_back(rstd);
    } else {
      x = fused ? linear_relu(x, net.weights_t[i], net.biases[i])
                : at::addmm(net.biases[i], x, net.weights_t[i]).relu_();
      if (saved) saved->normalized.emplace_back(), saved->means.emplace_back(), saved->rstds.emplace_back();
    }
    if (saved) saved->inputs.push_back(x);
  }
  Tensor out = at::addmm(net.biases[hidden], x, net.weights_t[hidden]);
  return net.tanh ? out.tanh_() : out;
}

// The gradient at layer i-1's output (before its activation) from the one at layer i's (i > 0): through layer i's
// weights, the ReLU and layer i-1's LayerNorm, whose gain and shift gradients are written when param_grads.
static Tensor down(const Net& net, const Saved& saved, const Tensor& dz, int64_t i, bool param_grads) {
  Tensor d = at::threshold_backward(dz.mm(net.weights_t[i].t()), saved.inputs[i], 0.0);
  const int64_t h = i - 1;
  if (!present(net.gains[h])) return d;
  const bool write = param_grads && present(net.gain_grads[h]) && present(net.shift_grads[h]);
  auto [d_in, d_gain, d_shift] = at::native_layer_norm_backward(
      d, saved.normalized[h], {d.size(1)}, saved.means[h], saved.rstds[h], net.gains[h], net.shifts[h],
      {true, write, write});
  if (write) net.gain_grads[h].copy_(d_gain), net.shift_grads[h].copy_(d_shift);
  return d_in;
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
    dz = down(net, saved, dz, i, param_grads);
  }
  return Tensor();
}

// backward() with parameter gradients, split over two threads: the input-gradient chain (dz of each layer from the
// one above, with the LayerNorm backward) on the helper, the weight and bias products on the main thread as each
// dz arrives. Each op is the one backward() calls on the same tensors, so the floats are the same.
struct Chain {
  Tensors dz;                 // dz[i]: gradient at layer i's output (before its activation)
  std::atomic<int> lowest{0}; // dz[lowest..] are ready
};

static void backward_chain(const Net& net, const Saved& saved, Chain& chain) {
  for (int64_t i = static_cast<int64_t>(net.weights_t.size()) - 1; i > 0; --i) {
    chain.dz[i - 1] = down(net, saved, chain.dz[i], i, true);
    chain.lowest.store(static_cast<int>(i - 1), std::memory_order_release);
  }
}

// flat.OptimizerStep's direct fused Adam: state = [param, grad, exp_avg, exp_avg_sq, step];
// hyper = [lr, beta1, beta2, weight_decay, eps].
// The kernel is elementwise in cache-line units, so running it on [begin, end) slices computes the same floats.
static void adam_range(const Tensors& s, const std::vector<double>& hyper, int64_t begin, int64_t end) {
  auto part = [&](const Tensor& t) { return t.slice(0, begin, end); };
  at::_fused_adam_({part(s[0])}, {part(s[1])}, {part(s[2])}, {part(s[3])}, {}, {s[4]}, hyper[0], hyper[1], hyper[2],
                   hyper[3], hyper[4], /*amsgrad=*/false, /*maximize=*/false, std::nullopt, std::nullopt);
}

static void adam(const Tensors& s, const std::vector<double>& hyper) {
  s[4].add_(1);
  adam_range(s, hyper, 0, s[0].numel());
}

// Where a flat vector is cut between the two threads: a multiple of 1024 elements, so each part's vector loop and
// tail are the whole vector's.
static int64_t cut(int64_t n) { return (n / 2) / 1024 * 1024; }

// How the two threads wait on each other (sb3_cheetah/threads.py names each value and passes them in).
struct Timing {
  std::chrono::microseconds yield_after, stall_after, sleep_after;  // spinning: yield; a wait this long is a stall;
                                                                    // the helper idle this long sleeps
  int stalls_to_give_up, stall_window;  // this many stalls within this many updates: back to one thread
};

// The second thread of the two-thread step: it waits for work spinning a little (an update comes every
// environment step), then sleeping; inside an update the two threads hand over through counters they spin on.
class Helper {
 public:
  using Clock = std::chrono::steady_clock;
  static constexpr int kFailed = 1 << 30;

  explicit Helper(const Timing& timing) : timing_(timing), thread_([this] { loop(); }) {}
  ~Helper() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_one();
    thread_.join();
  }

  // Run `work` on the helper; counters reset for this update.
  void post(std::function<void()> work) {
    main_stage.store(0), helper_stage.store(0);
#if HAS_MXCSR
    csr_ = _mm_getcsr();  // flush-denormal and rounding as on the calling thread, so the same floats
#endif
    work_ = std::move(work);
    posted_.fetch_add(1);
    if (sleeping_.load()) {
      std::lock_guard<std::mutex> lock(mutex_);
      wake_.notify_one();
    }
  }

  // Spin until `counter` reaches `value` (yielding after `yield_after`); a wait over `stall_after` counts as a
  // stall: the other thread was not running, the sign of a CPU shared with other programs.
  void wait(const std::atomic<int>& counter, int value) {
    wait_until([&] { return counter.load(std::memory_order_acquire) >= value; });
  }

  template <typename Ready>
  void wait_until(Ready ready) {
    if (ready()) return;
    const auto start = Clock::now();
    for (unsigned spins = 1; !ready(); ++spins) {
      CPU_RELAX();
      if (spins % 64 == 0 && Clock::now() - start > timing_.yield_after) std::this_thread::yield();  // 64: a
    }                                                                        // clock read is dearer than a pause
    if (Clock::now() - start > timing_.stall_after) stalls.fetch_add(1);
  }

  void finish() {  // the main thread's part is done: wait for the helper's, pass on its exception
    wait(helper_stage, kFailed + 1);
    if (error_) std::rethrow_exception(std::exchange(error_, nullptr));
  }

  std::atomic<int> main_stage{0}, helper_stage{0}, stalls{0};

 private:
  void loop() {
    at::init_num_threads();  // torch's thread count, one, as on the main thread
    uint64_t seen = 0;
    for (;;) {
      const auto start = Clock::now();
      while (posted_.load() == seen && Clock::now() - start < timing_.sleep_after) CPU_RELAX();
      if (posted_.load() == seen) {
        std::unique_lock<std::mutex> lock(mutex_);
        sleeping_.store(true);
        wake_.wait(lock, [&] { return stop_ || posted_.load() != seen; });
        sleeping_.store(false);
        if (stop_) return;
      }
      seen = posted_.load();
#if HAS_MXCSR
      if (_mm_getcsr() != csr_) _mm_setcsr(csr_);
#endif
      try {
        work_();
      } catch (...) {
        error_ = std::current_exception();
      }
      helper_stage.store(kFailed + 1, std::memory_order_release);
    }
  }

  std::function<void()> work_;
  std::exception_ptr error_;
  unsigned csr_ = 0;
  std::atomic<uint64_t> posted_{0};
  std::atomic<bool> sleeping_{false};
  bool stop_ = false;
  std::mutex mutex_;
  std::condition_variable wake_;
  const Timing timing_;
  std::thread thread_;  // last: starts after the members above exist
};

struct Update {
  Net mu, mu_target, q, q_target;
  Tensor online, target;
  int64_t action_row, fused_from;  // fused_from: the batch size from which `forward` uses oneDNN (see linear_relu)
  Timing timing;
  std::unique_ptr<Helper> helper;
  int stalls_in_window = 0, steps_in_window = 0;
  bool contended = false;  // two threads stalled on each other: one thread until Python resets it

  // timing: yield_after, stall_after, sleep_after (µs), stalls_to_give_up, stall_window (see Timing)
  Update(Net mu, Net mu_target, Net q, Net q_target, Tensor online, Tensor target, int64_t action_row,
         int64_t fused_from, std::vector<int64_t> t)
      : mu(std::move(mu)), mu_target(std::move(mu_target)), q(std::move(q)), q_target(std::move(q_target)),
        online(std::move(online)), target(std::move(target)), action_row(action_row), fused_from(fused_from),
        timing{std::chrono::microseconds(t.at(0)), std::chrono::microseconds(t.at(1)),
               std::chrono::microseconds(t.at(2)), static_cast<int>(t.at(3)), static_cast<int>(t.at(4))} {}

  // update.FastUpdate.step; batch = [s, a, r, s', 1 - d]; stats = [Q(s, μ(s)) sum, TD error² sum, Q(s, a) sum,
  // the actor loss's gradient -1/batch].
  void step(const Tensors& batch, double gamma, double tau, const Tensors& critic_state,
            const std::vector<double>& critic_hyper, const Tensors& actor_state,
            const std::vector<double>& actor_hyper, const Tensors& stats, bool two_threads) {
    if (two_threads && !contended) {
      step_two_threads(batch, gamma, tau, critic_state, critic_hyper, actor_state, actor_hyper, stats);
      return;
    }
    const Tensor &obs = batch[0], &actions = batch[1], &rewards = batch[2], &next_obs = batch[3],
                 &not_done = batch[4];
    const bool fused = obs.size(0) >= fused_from;
    // Critic, eq. (4).
    Tensor next_actions = forward(mu_target, next_obs, nullptr, fused);
    Tensor next_q = forward(q_target, at::cat({next_obs, next_actions}, 1), nullptr, fused);
    Tensor target_q = at::addcmul(rewards, not_done, next_q, gamma);
    Saved q_saved;
    Tensor q_value = forward(q, at::cat({obs, actions}, 1), &q_saved, fused);
    Tensor error = q_value.sub(target_q);
    backward(q, error.mul(2.0 / static_cast<double>(obs.size(0))), q_saved, true, -1);
    adam(critic_state, critic_hyper);
    // Actor, eq. (5), with the critic just updated.
    Saved mu_saved, q_pi_saved;
    Tensor pi = forward(mu, obs, &mu_saved, fused);
    Tensor q_pi = forward(q, at::cat({obs, pi}, 1), &q_pi_saved, fused);
    Tensor d_actions = backward(q, stats[3], q_pi_saved, false, action_row);
    backward(mu, at::tanh_backward(d_actions, pi), mu_saved, true, -1);
    adam(actor_state, actor_hyper);
    // Targets, eq. (11).
    target.lerp_(online, tau);
    stats[0].add_(q_pi);
    stats[1].addcmul_(error, error);
    stats[2].add_(q_value);
  }

  // step() on two threads: the same ops on the same tensors, each computed by one thread, in an order the data
  // allows. The helper runs the target branch beside the critic's and actor's forward passes, the input-gradient
  // chains beside the weight gradients, half of each Adam step and the soft update of each target beside the
  // main thread's work. After `stalls_to_give_up` stalls within `stall_window` updates it runs on one thread until
  // Python resets `contended`: on a CPU that other programs keep busy, nearly every update stalls (and takes many
  // times longer), while on an idle machine stalls are rare, if some come close together.
  void step_two_threads(const Tensors& batch, double gamma, double tau, const Tensors& critic_state,
                        const std::vector<double>& critic_hyper, const Tensors& actor_state,
                        const std::vector<double>& actor_hyper, const Tensors& stats) {
    TORCH_CHECK(critic_state[0].data_ptr() == online.data_ptr(), "the critic must lead the online storage");
    if (!helper) helper = std::make_unique<Helper>(timing);
    Helper& h = *helper;
    const Tensor &obs = batch[0], &actions = batch[1], &rewards = batch[2], &next_obs = batch[3],
                 &not_done = batch[4];
    const bool fused = obs.size(0) >= fused_from;
    const int64_t critic_size = critic_state[0].numel(), critic_cut = cut(critic_size);
    const int64_t actor_cut = cut(actor_state[0].numel()), target_cut = critic_size / 1024 * 1024;
    Tensor target_q;
    Chain critic_chain, actor_chain;
    critic_chain.dz.resize(q.weights_t.size()), actor_chain.dz.resize(mu.weights_t.size());
    // dz of the last layer is the main thread's own (the loss gradient).
    critic_chain.lowest.store(static_cast<int>(q.weights_t.size()) - 1);
    actor_chain.lowest.store(static_cast<int>(mu.weights_t.size()) - 1);
    Saved q_saved, mu_saved, q_pi_saved;

    h.post([&] {
      at::NoGradGuard no_grad;  // grad mode is per thread; nothing here needs autograd
      // Critic, eq. (4): the target branch.
      Tensor next_actions = forward(mu_target, next_obs, nullptr, fused);
      Tensor next_q = forward(q_target, at::cat({next_obs, next_actions}, 1), nullptr, fused);
      target_q = at::addcmul(rewards, not_done, next_q, gamma);
      h.helper_stage.store(1, std::memory_order_release);
      h.wait(h.main_stage, 1);
      backward_chain(q, q_saved, critic_chain);
      h.wait(h.main_stage, 2);
      adam_range(critic_state, critic_hyper, critic_cut, critic_size);
      h.helper_stage.store(2, std::memory_order_release);
      h.wait(h.main_stage, 3);
      target.slice(0, 0, target_cut).lerp_(online.slice(0, 0, target_cut), tau);  // the critic is final
      // Actor, eq. (5).
      h.wait(h.main_stage, 4);
      backward_chain(mu, mu_saved, actor_chain);
      h.wait(h.main_stage, 5);
      adam_range(actor_state, actor_hyper, actor_cut, actor_state[0].numel());
      h.helper_stage.store(3, std::memory_order_release);
      h.wait(h.main_stage, 6);
      target.slice(0, target_cut).lerp_(online.slice(0, target_cut), tau);  // eq. (11), the rest
    });
    try {
      Tensor q_value = forward(q, at::cat({obs, actions}, 1), &q_saved, fused);
      Tensor pi = forward(mu, obs, &mu_saved, fused);  // the actor before its update, as step() uses it
      h.wait(h.helper_stage, 1);
      Tensor error = q_value.sub(target_q);
      Tensor d_q = error.mul(2.0 / static_cast<double>(obs.size(0)));
      gradient_step(q, q_saved, critic_chain, d_q, critic_state, critic_hyper, critic_cut, 1, h);
      Tensor q_pi = forward(q, at::cat({obs, pi}, 1), &q_pi_saved, fused);
      Tensor d_actions = backward(q, stats[3], q_pi_saved, false, action_row);
      Tensor d_mu = at::tanh_backward(d_actions, pi);
      gradient_step(mu, mu_saved, actor_chain, d_mu, actor_state, actor_hyper, actor_cut, 4, h);
      stats[0].add_(q_pi);
      stats[1].addcmul_(error, error);
      stats[2].add_(q_value);
    } catch (...) {
      h.main_stage.store(Helper::kFailed, std::memory_order_release);  // let the helper run out
      h.finish();  // the helper's error first, if it had one: the main thread's may follow from it
      throw;
    }
    h.finish();
    count_stalls(h.stalls.exchange(0));
  }

  // The main thread's part of one network's gradient step, from main stage `stage` on: the loss gradient handed to
  // the helper's chain (stage), the weight gradients, the step count (stage + 1: the helper may start its half of
  // Adam), this thread's half of Adam, then the helper's half awaited (its stage 2 for the critic, 3 for the actor)
  // before stage + 2 (the network is updated).
  static void gradient_step(const Net& net, const Saved& saved, Chain& chain, Tensor d_out, const Tensors& state,
                            const std::vector<double>& hyper, int64_t cut, int stage, Helper& h) {
    chain.dz.back() = std::move(d_out);
    h.main_stage.store(stage, std::memory_order_release);
    weight_grads(net, saved, chain, h);
    state[4].add_(1);
    h.main_stage.store(stage + 1, std::memory_order_release);
    adam_range(state, hyper, 0, cut);
    h.wait(h.helper_stage, stage == 1 ? 2 : 3);
    h.main_stage.store(stage + 2, std::memory_order_release);
  }

  // The main thread's half of a split backward: layer i's weight and bias gradients once dz[i] is ready.
  static void weight_grads(const Net& net, const Saved& saved, Chain& chain, Helper& h) {
    for (int64_t i = static_cast<int64_t>(net.weights_t.size()) - 1; i >= 0; --i) {
      h.wait_until([&] { return chain.lowest.load(std::memory_order_acquire) <= i; });
      Tensor weight_grad = net.weight_grads_t[i], bias_grad = net.bias_grads[i];
      at::mm_out(weight_grad, saved.inputs[i].t(), chain.dz[i]);
      at::sum_out(bias_grad, chain.dz[i], {0});
    }
  }

  void count_stalls(int stalls) {
    stalls_in_window += stalls;
    if (stalls_in_window >= timing.stalls_to_give_up) contended = true;
    if (++steps_in_window == timing.stall_window) stalls_in_window = 0, steps_in_window = 0;
  }
};

PYBIND11_MODULE(TORCH_EXTENSION_NAME, m) {
  pybind11::class_<Net>(m, "Net")
      .def(pybind11::init<Tensors, Tensors, Tensors, Tensors, Tensors, Tensors, Tensors, Tensors,
                          std::vector<double>, bool>());
  pybind11::class_<Update>(m, "Update")
      .def(pybind11::init<Net, Net, Net, Net, Tensor, Tensor, int64_t, int64_t, std::vector<int64_t>>())
      .def("step", &Update::step)
      .def_readwrite("contended", &Update::contended);
}
