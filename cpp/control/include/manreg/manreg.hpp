// The control library: everything a flight stack needs (the simulator is manreg/simulator.hpp).
#pragma once

#include "manreg/controller.hpp"
#include "manreg/feedback_linearization.hpp"
#include "manreg/gains.hpp"
#include "manreg/model.hpp"
#include "manreg/projection.hpp"
#include "manreg/reference_time.hpp"
#include "manreg/status.hpp"
#include "manreg/trajectory.hpp"
#include "manreg/types.hpp"
#include "manreg/vehicle.hpp"
