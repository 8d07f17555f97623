# The ground layer: value types every layer shares and the camera model.
sphered_add_layer(common
  SOURCES frame.cpp
          geometry.cpp            # Ellipse, Conic
          measurement.cpp         # Measurement, SphereResult
          target.cpp              # TargetPose (quaternion, Euler angles, sigma)
          camera_model.cpp        # CameraModel, point undistortion
          config_section.cpp      # strict YAML reading (ConfigSection)
          calibration_config.cpp  # the calibration keys
          ip_network.cpp          # CIDR allow-lists (modbus.allow, http.allow)
  PUBLIC_LIBS opencv_core opencv_imgproc opencv_calib3d Eigen3::Eigen yaml-cpp spdlog::spdlog Threads::Threads)
