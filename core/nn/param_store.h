// All parameters of a model in one contiguous buffer, their gradients in another.
//
// Layers register their tensors while the model is built (add / add_buffer), then the
// model calls finalize() once; from then on a layer reads its tensors as Eigen::Map
// views into the buffers.  One buffer means one allreduce of the gradients per step,
// a checkpoint that is a straight copy, and an optimizer that is one loop.
//
// Names are PyTorch's state_dict names ("backbone.conv1.weight"), so the reference
// oracle and checkpoints line up by name.  Every tensor is a column-major matrix:
//   Conv1d(k=1)/Linear weight  out × in       bias, BatchNorm vectors  C × 1
// Buffers (BatchNorm running statistics) live apart: they are state, not parameters,
// and have no gradient.
#pragma once

#include "core/nn/rng.h"
#include "core/nn/tensor.h"

#include <Eigen/Core>

#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

namespace autorig::nn {

class ThreadPool;
class BatchStatReducer;

enum class Init {
  kZero,
  kOne,
  kUniformFanIn,  // U(−1/√fan_in, 1/√fan_in): PyTorch's default for Conv1d/Linear weight and bias
  kNormal,        // N(0, 1): learned queries
};

struct TensorSpec {
  std::string name;
  Index rows = 0;
  Index cols = 0;
  Index offset = 0;  // into values()/grads() (parameters) or buffers()
  Init init = Init::kZero;
  Index fan_in = 0;
  Index size() const { return rows * cols; }
};

using TensorId = std::size_t;

template <class T>
class ParamStore {
 public:
  ParamStore() = default;
  ParamStore(const ParamStore&) = delete;  // layers hold pointers to their store
  ParamStore& operator=(const ParamStore&) = delete;

  TensorId add(std::string name, Index rows, Index cols, Init init, Index fan_in = 0) {
    return register_into(params_, param_size_, std::move(name), rows, cols, init, fan_in);
  }
  TensorId add_buffer(std::string name, Index rows, Index cols, Init init) {
    return register_into(buffers_, buffer_size_, std::move(name), rows, cols, init, 0);
  }

  // Allocates the buffers and fills them by initialize(seed).
  void finalize(std::uint64_t seed) {
    if (finalized_) throw std::logic_error("ParamStore::finalize called twice");
    values_.assign(static_cast<std::size_t>(param_size_), T(0));
    grads_.assign(static_cast<std::size_t>(param_size_), T(0));
    buffer_values_.assign(static_cast<std::size_t>(buffer_size_), T(0));
    finalized_ = true;
    initialize(seed);
  }

  // Each tensor draws from its own generator seeded by (seed, name): initialization
  // does not depend on the order in which layers were registered.
  void initialize(std::uint64_t seed) {
    for (const auto& s : params_) fill(s, values_.data(), seed);
    for (const auto& s : buffers_) fill(s, buffer_values_.data(), seed);
  }

  MatMap<T> value(TensorId id) { return view(params_[id], values_.data()); }
  MatMap<T> grad(TensorId id) { return view(params_[id], grads_.data()); }
  MatMap<T> buffer(TensorId id) { return view(buffers_[id], buffer_values_.data()); }

  void zero_grad() { std::fill(grads_.begin(), grads_.end(), T(0)); }

  Index size() const { return param_size_; }
  Index buffer_size() const { return buffer_size_; }
  T* values() { return values_.data(); }
  T* grads() { return grads_.data(); }
  T* buffers() { return buffer_values_.data(); }
  const T* values() const { return values_.data(); }
  const T* grads() const { return grads_.data(); }
  const T* buffers() const { return buffer_values_.data(); }

  // The thread pool the model's layers compute on (nullptr: the calling thread).  Not
  // owned; set by the process that runs the model.
  ThreadPool* pool() const { return pool_; }
  void set_pool(ThreadPool* pool) { pool_ = pool; }

  // Synchronized BatchNorm (core/nn/batch_stat_reducer.h): when set, the model's
  // BatchNorm layers reduce their training statistics through it.  Not owned.
  BatchStatReducer* batch_stat_reducer() const { return batch_stat_reducer_; }
  void set_batch_stat_reducer(BatchStatReducer* r) { batch_stat_reducer_ = r; }

  const std::vector<TensorSpec>& param_specs() const { return params_; }
  const std::vector<TensorSpec>& buffer_specs() const { return buffers_; }

  // Lookup by name, for loaders and tests; nullptr when absent.
  const TensorSpec* find_param(const std::string& name) const { return find(params_, name); }
  const TensorSpec* find_buffer(const std::string& name) const { return find(buffers_, name); }

 private:
  TensorId register_into(std::vector<TensorSpec>& list, Index& size, std::string name, Index rows,
                         Index cols, Init init, Index fan_in) {
    if (finalized_) throw std::logic_error("ParamStore: add after finalize: " + name);
    if (rows <= 0 || cols <= 0) throw std::invalid_argument("ParamStore: empty tensor " + name);
    if (!names_.insert(name).second)
      throw std::invalid_argument("ParamStore: duplicate tensor name " + name);
    list.push_back(TensorSpec{std::move(name), rows, cols, size, init, fan_in});
    size += rows * cols;
    return list.size() - 1;
  }

  static const TensorSpec* find(const std::vector<TensorSpec>& list, const std::string& name) {
    for (const auto& s : list)
      if (s.name == name) return &s;
    return nullptr;
  }

  MatMap<T> view(const TensorSpec& s, T* base) {
    if (!finalized_) throw std::logic_error("ParamStore: access before finalize: " + s.name);
    return MatMap<T>(base + s.offset, s.rows, s.cols);
  }

  static std::uint64_t name_hash(const std::string& name) {  // FNV-1a
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char c : name) h = (h ^ c) * 1099511628211ull;
    return h;
  }

  static void fill(const TensorSpec& s, T* base, std::uint64_t seed) {
    T* p = base + s.offset;
    Rng rng(seed ^ name_hash(s.name));
    const double bound = s.fan_in > 0 ? 1.0 / std::sqrt(static_cast<double>(s.fan_in)) : 0.0;
    for (Index i = 0; i < s.size(); ++i) {
      switch (s.init) {
        case Init::kZero: p[i] = T(0); break;
        case Init::kOne: p[i] = T(1); break;
        case Init::kUniformFanIn: p[i] = static_cast<T>(rng.uniform(-bound, bound)); break;
        case Init::kNormal: p[i] = static_cast<T>(rng.normal()); break;
      }
    }
  }

  std::vector<TensorSpec> params_, buffers_;
  std::unordered_set<std::string> names_;
  Index param_size_ = 0, buffer_size_ = 0;
  // Aligned like Eigen's own matrices: Eigen picks its vectorized paths by address, so a
  // buffer whose alignment varied with the heap would round differently from run to run.
  std::vector<T, Eigen::aligned_allocator<T>> values_, grads_, buffer_values_;
  bool finalized_ = false;
  ThreadPool* pool_ = nullptr;
  BatchStatReducer* batch_stat_reducer_ = nullptr;
};

}  // namespace autorig::nn
