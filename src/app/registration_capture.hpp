#pragma once
// Live registration capture (issue #12, docs/registration.md): the robot
// writes its flange pose into holding registers 10..25 and triggers; for each
// triggered result the Modbus poll thread hands the pose and the result here,
// and they are appended to DIR/poses.csv and DIR/measurements.jsonl in the
// formats sphered-register reads, paired by frame name.
//
// Threading: constructed on the main thread at start-up (throws StartupError
// when DIR cannot be written); record() is called on the Modbus poll thread
// only.
#include <cstdint>
#include <fstream>
#include <optional>
#include <string>

#include "modbus/plc_state.hpp"
#include "registration/robot_pose.hpp"

namespace sphered {

class RegistrationCapture {
 public:
  explicit RegistrationCapture(const std::string& dir);
  // false (and a warning) when the pose cannot be recorded: unknown
  // convention code, a convention other than the file's, a write failure.
  bool record(const modbus::RobotPoseSample& pose, const PublishedResult& result);
  std::uint64_t recorded() const { return recorded_; }

 private:
  std::string dir_;
  std::ofstream poses_, meas_;
  std::optional<registration::PoseConvention> convention_;  // the file's, once known
  std::uint64_t recorded_ = 0;
};

// holding 11: 1 kuka, 2 abb, 3 fanuc, 4 ur.
std::optional<registration::PoseConvention> pose_convention_from_code(std::uint16_t code);

}  // namespace sphered
