// Our thin bridge to the upstream Ruckig core with the degrees of freedom fixed at compile
// time (ruckig::Ruckig<7>): every container is a std::array, so an update allocates nothing
// (the generic bindings use Ruckig<0>, whose std::vectors are copied on every call).
#pragma once

#include <array>
#include <cstdint>
#include <memory>

#include <ruckig/ruckig.hpp>

#include "rust/cxx.h"

namespace ca_traj {

struct Limits7;
struct Sample7;

// Ruckig in the velocity interface, 7 joints, with its input and output objects.
class Ruckig7 {
public:
    Ruckig7(const Limits7& limits, double period_s);
    // One cycle from `current` toward `target_velocity`; writes the state one period later
    // into `next`. Returns Ruckig's result code (0 working, 1 finished, < 0 an error).
    int32_t step(const Sample7& current, const std::array<double, 7>& target_velocity, Sample7& next);
    // Time (s) until the last target is reached, as predicted at the last calculation.
    double time_to_target_s() const;
    // Forgets the current trajectory: the next step recalculates.
    void reset();

private:
    ruckig::Ruckig<7> ruckig_;
    ruckig::InputParameter<7> input_;
    ruckig::OutputParameter<7> output_;
};

std::unique_ptr<Ruckig7> ruckig7_new(const Limits7& limits, double period_s);

}  // namespace ca_traj
