// Explicit instantiations of the per-tick control law for the three scalar sets: callers that
// link the library get one copy of each, and the library's size (arm-none-eabi-size) is the
// real cost of the control core on a board.
#include "dservo/control/servo.hpp"

namespace dservo::control {

#define DSERVO_INSTANTIATE(SET)                                                              \
  template ServoConfigResult<SET> make_servo_config<SET>(const Design&, const ServoOptions&); \
  template void servo_reset<SET>(const ServoConfig<SET>&, ServoState<SET>&, SET::angle,      \
                                 SET::volt);                                                 \
  template ServoOutput<SET> servo_apply<SET>(const ServoConfig<SET>&, ServoState<SET>&,      \
                                             const ServoInput<SET>&);

DSERVO_INSTANTIATE(FloatScalars<float>)
DSERVO_INSTANTIATE(FloatScalars<double>)
DSERVO_INSTANTIATE(FixedScalars)

#undef DSERVO_INSTANTIATE

}  // namespace dservo::control
