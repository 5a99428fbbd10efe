// Explicit instantiations of the core's templates: compiles every member of
// every class for both scalars and the supported chain sizes, so the
// firmware's warnings (errors here) and -fno-exceptions -fno-rtti are
// checked on all of it, on the host and in the cross build.
#include "fw/agat_law.hpp"
#include "fw/control_step.hpp"
#include "fw/chain_model.hpp"
#include "fw/pendubot_model.hpp"
#include "fw/reference.hpp"

namespace fw {

template struct PendubotParams<float>;
template struct PendubotParams<double>;
template class PendubotModel<float>;
template class PendubotModel<double>;
template class PendubotAgatLaw<float>;
template class PendubotAgatLaw<double>;
template struct Reference<float>;
template struct Reference<double>;

#define AGAT_INSTANTIATE_CHAIN(S, N) \
  template struct ChainParams<S, N>; \
  template class ChainModel<S, N>;

AGAT_INSTANTIATE_CHAIN(float, 2)
AGAT_INSTANTIATE_CHAIN(double, 2)
AGAT_INSTANTIATE_CHAIN(float, 3)
AGAT_INSTANTIATE_CHAIN(double, 3)
AGAT_INSTANTIATE_CHAIN(float, 4)
AGAT_INSTANTIATE_CHAIN(double, 4)
AGAT_INSTANTIATE_CHAIN(float, 5)
AGAT_INSTANTIATE_CHAIN(double, 5)
AGAT_INSTANTIATE_CHAIN(float, 6)
AGAT_INSTANTIATE_CHAIN(double, 6)
#undef AGAT_INSTANTIATE_CHAIN

#define AGAT_INSTANTIATE_LAW(S, N, L) template class ChainAgatLaw<S, N, L>;
AGAT_INSTANTIATE_LAW(float, 2, 1)
AGAT_INSTANTIATE_LAW(double, 2, 1)
AGAT_INSTANTIATE_LAW(float, 3, 1)
AGAT_INSTANTIATE_LAW(double, 3, 1)
AGAT_INSTANTIATE_LAW(float, 4, 2)
AGAT_INSTANTIATE_LAW(double, 4, 2)
AGAT_INSTANTIATE_LAW(double, 5, 2)
AGAT_INSTANTIATE_LAW(double, 6, 3)
AGAT_INSTANTIATE_LAW(double, 6, 1)
#undef AGAT_INSTANTIATE_LAW

}  // namespace fw

// The MIT/AK codec for both scalars.
#include "fw/mit_protocol.hpp"

namespace fw {
namespace mit {
template CanFrame EncodeCommand<float>(std::uint8_t, const Command<float>&, const DriveProfile<float>&);
template CanFrame EncodeCommand<double>(std::uint8_t, const Command<double>&, const DriveProfile<double>&);
template DecodeStatus DecodeCommand<float>(const CanFrame&, std::uint8_t, const DriveProfile<float>&, Command<float>*);
template DecodeStatus DecodeCommand<double>(const CanFrame&, std::uint8_t, const DriveProfile<double>&,
                                            Command<double>*);
template CanFrame EncodeReply<float>(std::uint32_t, std::uint8_t, float, float, float, const DriveProfile<float>&);
template CanFrame EncodeReply<double>(std::uint32_t, std::uint8_t, double, double, double,
                                      const DriveProfile<double>&);
template DecodeStatus DecodeReply<float>(const CanFrame&, std::uint32_t, const DriveProfile<float>&, Reply<float>*);
template DecodeStatus DecodeReply<double>(const CanFrame&, std::uint32_t, const DriveProfile<double>&,
                                          Reply<double>*);
}  // namespace mit
template class ControlStep<float, 2, 1>;
template class ControlStep<double, 2, 1>;
template class ControlStep<double, 4, 2>;
template class PositionUnwrapper<float>;
}  // namespace fw

// The drives, the supervisor and the firmware node: the MCU runs float.
#include "fw/firmware_node.hpp"
#include "fw/mit_drive_set.hpp"
#include "fw/supervisor.hpp"
namespace fw {
template struct SupervisorConfig<float>;
template struct SupervisorConfig<double>;
template class MitDriveSet<float, 2>;
template class MitDriveSet<double, 2>;
template class MitDriveSet<double, 4>;
template class FirmwareNode<float, 2, 1>;
template class FeedbackMonitor<double, 2>;
template struct NodeConfig<float>;
template struct NodeConfig<double>;
template ConfigIssue Validate(const NodeConfig<float>&);
template ConfigIssue Validate(const NodeConfig<double>&);
template bool ProfileOf(DriveModel, DriveProfile<float>*);
template class FirmwareNode<double, 2, 1>;
template class FirmwareNode<double, 3, 1>;
template class FirmwareNode<double, 4, 2>;
// The pieces the node is made of, on their own (each joins the day it is
// written: STYLE).
template class ModelMonitor<float, 2>;
template class ModelMonitor<double, 4>;
template class BusMonitor<float>;
template class ReferenceClock<float>;
template class ReferenceClock<double>;
template class MultiTurnPosition<float>;
template class MultiTurnPosition<double>;
template struct NullSpaceTask<float>;
template class ArmingPrediction<float, 2, 1>;
template class ArmingPrediction<double, 2, 1>;
template class ArmingPrediction<float, 3, 1>;
template class ArmingPrediction<double, 4, 2>;
}  // namespace fw

#include "fw/board_protocol.hpp"

namespace fw {
namespace board {
template class OperatorLink<float, 2>;
template class OperatorLink<double, 4>;
}  // namespace board
}  // namespace fw
