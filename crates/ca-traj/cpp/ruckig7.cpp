#include "ca-traj/cpp/ruckig7.hpp"
#include "ca-traj/src/bridge.rs.h"

namespace ca_traj {

Ruckig7::Ruckig7(const Limits7& limits, double period_s) : ruckig_(period_s) {
    input_.control_interface = ruckig::ControlInterface::Velocity;
    // Phase synchronisation (time synchronisation where phase is impossible): see backend.rs.
    input_.synchronization = ruckig::Synchronization::Phase;
    input_.max_velocity = limits.max_velocity;
    input_.max_acceleration = limits.max_acceleration;
    input_.max_jerk = limits.max_jerk;
}

int32_t Ruckig7::step(const Sample7& current, const std::array<double, 7>& target_velocity, Sample7& next) {
    input_.current_position = current.position;
    input_.current_velocity = current.velocity;
    input_.current_acceleration = current.acceleration;
    input_.target_velocity = target_velocity;
    const ruckig::Result result = ruckig_.update(input_, output_);
    next.position = output_.new_position;
    next.velocity = output_.new_velocity;
    next.acceleration = output_.new_acceleration;
    return static_cast<int32_t>(result);
}

double Ruckig7::time_to_target_s() const {
    const double left = output_.trajectory.get_duration() - output_.time;
    return left > 0.0 ? left : 0.0;
}

void Ruckig7::reset() { ruckig_.reset(); }

std::unique_ptr<Ruckig7> ruckig7_new(const Limits7& limits, double period_s) {
    return std::make_unique<Ruckig7>(limits, period_s);
}

}  // namespace ca_traj
