// Reference generators for a passive joint: value and analytic first and
// second time derivatives.
//   constant:  r = value
//   rotation:  r = phase + rate t
//   sine:      r = offset + amplitude sin(2 pi f t)
#pragma once

#include <cmath>
#include <limits>
#include <cstdint>

#include "fw/error_code.hpp"
#include "fw/scalar_math.hpp"

namespace fw {

template <typename Scalar>
struct ReferenceSample {
  Scalar q_rad{};
  Scalar dq_rad_s{};
  Scalar ddq_rad_s2{};
};

enum class ReferenceKind : std::uint8_t { kConstant = 0, kRotation = 1, kSine = 2 };

template <typename Scalar>
struct Reference {
  ReferenceKind kind{ReferenceKind::kConstant};
  Scalar value_rad{};         // constant
  Scalar phase_rad{};         // rotation
  Scalar rate_rad_s{};        // rotation
  Scalar offset_rad{};        // sine
  Scalar amplitude_rad{};     // sine
  Scalar frequency_hz{};      // sine

  static Reference Constant(Scalar value) {
    Reference r;
    r.kind = ReferenceKind::kConstant;
    r.value_rad = value;
    return r;
  }
  static Reference Rotation(Scalar phase, Scalar rate) {
    Reference r;
    r.kind = ReferenceKind::kRotation;
    r.phase_rad = phase;
    r.rate_rad_s = rate;
    return r;
  }
  static Reference Sine(Scalar offset, Scalar amplitude, Scalar frequency) {
    Reference r;
    r.kind = ReferenceKind::kSine;
    r.offset_rad = offset;
    r.amplitude_rad = amplitude;
    r.frequency_hz = frequency;
    return r;
  }

  // The reference at time t_s. The rotation's angle is not wrapped: the law
  // wraps the error.
  ReferenceSample<Scalar> Evaluate(Scalar t_s) const {
    ReferenceSample<Scalar> s;
    switch (kind) {
      case ReferenceKind::kConstant:
        s.q_rad = value_rad;
        break;
      case ReferenceKind::kRotation:
        s.q_rad = phase_rad + rate_rad_s * t_s;
        s.dq_rad_s = rate_rad_s;
        break;
      case ReferenceKind::kSine: {
        const Scalar w = Scalar(2) * kPi<Scalar> * frequency_hz;
        const Scalar sn = std::sin(w * t_s);
        const Scalar cs = std::cos(w * t_s);
        s.q_rad = offset_rad + amplitude_rad * sn;
        s.dq_rad_s = amplitude_rad * w * cs;
        s.ddq_rad_s2 = -amplitude_rad * w * w * sn;
        break;
      }
    }
    return s;
  }
};

template <typename Scalar>
inline ErrorCode Validate(const Reference<Scalar>& r) {
  switch (r.kind) {
    case ReferenceKind::kConstant:
      return IsFinite(r.value_rad) ? ErrorCode::kOk : ErrorCode::kReferenceInvalid;
    case ReferenceKind::kRotation:
      return (IsFinite(r.phase_rad) && IsFinite(r.rate_rad_s)) ? ErrorCode::kOk
                                                               : ErrorCode::kReferenceInvalid;
    case ReferenceKind::kSine:
      return (IsFinite(r.offset_rad) && IsFinite(r.amplitude_rad) && IsFinite(r.frequency_hz) &&
              r.frequency_hz >= Scalar(0))
                 ? ErrorCode::kOk
                 : ErrorCode::kReferenceInvalid;
  }
  return ErrorCode::kReferenceInvalid;
}

// The largest |dq| and |ddq| a reference ever has (analytic; for the
// supervisor's feasibility check at arming).
template <typename Scalar>
inline Scalar MaxSpeed(const Reference<Scalar>& r) {
  switch (r.kind) {
    case ReferenceKind::kConstant: return Scalar(0);
    case ReferenceKind::kRotation: return std::fabs(r.rate_rad_s);
    case ReferenceKind::kSine: return std::fabs(r.amplitude_rad) * Scalar(2) * kPi<Scalar> * std::fabs(r.frequency_hz);
  }
  return std::numeric_limits<Scalar>::infinity();
}
template <typename Scalar>
inline Scalar MaxAcceleration(const Reference<Scalar>& r) {
  if (r.kind != ReferenceKind::kSine) return Scalar(0);
  const Scalar w = Scalar(2) * kPi<Scalar> * r.frequency_hz;
  return std::fabs(r.amplitude_rad) * w * w;
}

}  // namespace fw
