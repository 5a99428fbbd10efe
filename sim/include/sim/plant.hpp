// The plant as the simulator and the plant node share it: the scenario's
// chain parameters, the model used to integrate it (the pendubot's closed
// form for N = 2), and deterministic Gaussian noise.
#pragma once

#include <cmath>
#include <cstdint>

#include "fw/chain_model.hpp"
#include "fw/pendubot_model.hpp"
#include "sim/scenario.hpp"

namespace sim {

// Deterministic Gaussian noise: splitmix64 and Box-Muller (same numbers on
// every platform, unlike std::normal_distribution).
class Gaussian {
 public:
  explicit Gaussian(std::uint64_t seed) : state_(seed) {}
  double Next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = 0.0;
    do {
      u1 = Uniform();
    } while (u1 <= 0.0);
    const double u2 = Uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    spare_ = r * std::sin(2.0 * M_PI * u2);
    has_spare_ = true;
    return r * std::cos(2.0 * M_PI * u2);
  }

 private:
  double Uniform() {  // [0, 1)
    std::uint64_t z = (state_ += 0x9E3779B97F4A7C15ULL);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ULL;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBULL;
    z ^= z >> 31;
    return static_cast<double>(z >> 11) * (1.0 / 9007199254740992.0);
  }
  std::uint64_t state_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

template <int N>
fw::ChainParams<double, N> ChainParamsOf(const Scenario& s) {
  fw::ChainParams<double, N> p;
  for (int i = 0; i < N; ++i) p.links[static_cast<std::size_t>(i)] = s.links[static_cast<std::size_t>(i)];
  p.g_m_s2 = s.g_m_s2;
  p.coulomb_width_rad_s = s.coulomb_width_rad_s;
  return p;
}

template <int N>
struct PlantFor {
  using Model = fw::ChainModel<double, N>;
  static Model Make(const Scenario& s) { return Model(ChainParamsOf<N>(s)); }
};
template <>
struct PlantFor<2> {  // the pendubot's closed form: the same dynamics, faster
  using Model = fw::PendubotModel<double>;
  static Model Make(const Scenario& s) { return Model(fw::PendubotFromChain(ChainParamsOf<2>(s))); }
};

}  // namespace sim
