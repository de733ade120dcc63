# hal/arm — the Franka model. Its peer test (tests/peers/franka_kdl_test.cpp) links Orocos KDL
# (Debian liborocos-kdl-dev; pkg-config orocos-kdl gives -lorocos-kdl). Peers are host-only (the
# Makefile leaves tests/peers out of cross builds).
ifeq ($(CROSS),)
  EXT_LIBS_TEST += -lorocos-kdl
endif
