# hal/arm — the Franka model. Its peer test (tests/peers/franka_kdl_test.cpp) links Orocos KDL
# (Debian liborocos-kdl-dev; pkg-config orocos-kdl gives -lorocos-kdl). Debian ships KDL as a shared
# library only, so the static cross build leaves that test out.
ifeq ($(CROSS),)
  EXT_LIBS_TEST += -lorocos-kdl
else
  EXCLUDE_TESTS += tests/peers/franka_kdl_test.cpp
endif
