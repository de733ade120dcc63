# tests/peers — independent implementations the tests compare against.
# Orocos KDL (Debian liborocos-kdl-dev; pkg-config orocos-kdl gives -lorocos-kdl) for the Franka kinematics.
EXT_LIBS_TEST += -lorocos-kdl
