// No allocation in the law and the model: Eigen's run-time malloc check
// (EIGEN_RUNTIME_NO_MALLOC, allocation disallowed only around the calls) and
// a counting global operator new / malloc hook over 10^6 evaluations each.
// Assertions must be on here: eigen_assert is what fires on an allocation.
#undef NDEBUG
#define EIGEN_RUNTIME_NO_MALLOC
#include <catch2/catch.hpp>
#include <atomic>
#include <cstdlib>
#include <new>

#include "fw/agat_law.hpp"
#include "sim/rk4.hpp"
#include "sim/seed_cases.hpp"

namespace {
std::atomic<long> g_news{0};     // operator new calls
std::atomic<long> g_mallocs{0};  // malloc-family calls (operator new's included)
std::atomic<bool> g_counting{false};
}  // namespace
void AgatCountAllocation(bool from_operator_new) {
  if (!g_counting.load(std::memory_order_relaxed)) return;
  (from_operator_new ? g_news : g_mallocs).fetch_add(1);
}
#include "counting_allocator.hpp"

namespace {

// Runs fn() `count` times with Eigen's malloc disallowed and the counters on;
// returns the number of allocations seen.
template <typename Fn>
long CountAllocations(long count, Fn&& fn) {
  g_news = 0;
  g_mallocs = 0;
  Eigen::internal::set_is_malloc_allowed(false);
  g_counting = true;
  for (long i = 0; i < count; ++i) fn(i);
  g_counting = false;
  Eigen::internal::set_is_malloc_allowed(true);
  return g_news.load() + g_mallocs.load();
}

constexpr long kEvaluations = 1000000;

}  // namespace

TEST_CASE("the hook counts: a std::vector allocation is seen", "[no_alloc]") {
  g_news = 0;
  g_mallocs = 0;
  g_counting = true;
  {
    std::vector<int>* v = new std::vector<int>(100);
    delete v;
    void* p = std::malloc(16);
    std::free(p);
  }
  g_counting = false;
  CHECK(g_news.load() == 2);  // the vector object and its buffer
#if !defined(AGAT_SANITIZE)
  CHECK(g_mallocs.load() == 3);  // those two through operator new, and the malloc
#endif
}

TEST_CASE("pendubot law + model: 10^6 evaluations, 0 allocations", "[no_alloc]") {
  fw::PendubotAgatLaw<double> law;
  REQUIRE(law.Init(sim::SeedPendubot1(), {3.0, 2.0, 1.5, -1.5, -2.0}) == fw::ErrorCode::kOk);
  fw::PendubotAgatLaw<float> law_f;
  REQUIRE(law_f.Init(sim::SeedPendubot1().Cast<float>(), {3.0f, 2.0f, 1.5f, -1.5f, -2.0f}) ==
          fw::ErrorCode::kOk);
  const fw::Reference<double> ref = fw::Reference<double>::Rotation(0.0, 1.0);
  double sink = 0.0;
  long ok = 0;
  const long n = CountAllocations(kEvaluations, [&](long i) {
    const double t = 1e-3 * static_cast<double>(i);
    const Eigen::Vector2d q(std::sin(t), 0.8 * std::cos(1.3 * t));
    const Eigen::Vector2d dq(std::cos(t), -std::sin(0.7 * t));
    fw::PendubotLawOutput<double> out;
    ok += law.Compute(q, dq, ref.Evaluate(t), &out) == fw::ErrorCode::kOk;
    const Eigen::Vector2d ddq = law.model().Acceleration(q, dq, Eigen::Vector2d(out.u1_Nm, 0.0));
    fw::PendubotLawOutput<float> out_f;
    law_f.Compute(q.cast<float>(), dq.cast<float>(), {static_cast<float>(t), 1.0f, 0.0f}, &out_f);
    sink += ddq(1) + static_cast<double>(out_f.u1_Nm);
  });
  CHECK(n == 0);
  CHECK(ok == kEvaluations);
  CHECK(std::isfinite(sink));
}

TEST_CASE("chain laws (3, {3}) and (4, {3, 4}) + RK4 plant step: 10^6 evaluations, 0 allocations",
          "[no_alloc]") {
  fw::ChainParams<double, 4> p4;
  for (auto& l : p4.links) l = fw::LinkParams<double>::UniformRod(0.3, 0.5);
  fw::ChainParams<double, 3> p3;
  for (auto& l : p3.links) l = fw::LinkParams<double>::UniformRod(0.3, 0.5);
  const fw::AgatGains<double> g{3.0, 2.0, 1.5, -1.5, -2.0};
  fw::ChainAgatLaw<double, 4, 2> law4;
  fw::ChainAgatLaw<double, 3, 1> law3;
  REQUIRE(law4.Init(p4, {2, 3}, {g, g}) == fw::ErrorCode::kOk);
  REQUIRE(law3.Init(p3, {2}, {g}) == fw::ErrorCode::kOk);
  const fw::PendubotModel<double> plant(sim::SeedPendubot1());
  sim::MechanicalState<fw::PendubotModel<double>> x;
  x.q_rad << 0.1, 0.2;
  double sink = 0.0;
  long ok = 0;
  const long n = CountAllocations(kEvaluations, [&](long i) {
    const double t = 1e-3 * static_cast<double>(i);
    const Eigen::Vector4d q(std::sin(t), 0.3, 0.4 * std::cos(t), 0.2);
    const Eigen::Vector4d dq(0.1, -0.2, 0.3, std::cos(t));
    fw::ChainAgatLaw<double, 4, 2>::Output o4;
    ok += law4.Compute(q, dq, {fw::ReferenceSample<double>{t, 1.0, 0.0}, fw::ReferenceSample<double>{}},
                       &o4) == fw::ErrorCode::kOk;
    fw::ChainAgatLaw<double, 3, 1>::Output o3;
    ok += law3.Compute(q.head<3>(), dq.head<3>(), {fw::ReferenceSample<double>{0.5, 0.0, 0.0}}, &o3) ==
          fw::ErrorCode::kOk;
    sim::Rk4Step(plant, Eigen::Vector2d(0.01 * std::sin(t), 0.0), 2.5e-4, &x);
    sink += o4.tau_act_Nm.sum() + o3.tau_act_Nm.sum() + x.q_rad(0);
  });
  CHECK(n == 0);
  CHECK(ok == 2 * kEvaluations);
  CHECK(std::isfinite(sink));
}
