# firmware — the executive (svla-run). Its DDS parts (*_dds.cpp: telemetry, remote inference, the
# policy server) need Fast DDS like hal/dds; with SVLA_DDS=0 they are left out and the rest is built
# with -DSVLA_NO_DDS.
SVLA_DDS ?= 1
ifneq ($(SVLA_DDS),1)
EXCLUDE_SRCS += $(wildcard firmware/*_dds.cpp)
CPPFLAGS     += -DSVLA_NO_DDS
else
# Everything in firmware/ may include the generated DDS headers through hal/dds/messages.h (named
# here directly: hal/dds/module.mk, which defines them, is read after this file).
$(patsubst %.cpp,$(OBJ)/%.o,$(wildcard firmware/*.cpp tests/firmware/*.cpp)): | \
    $(GEN)/hal/dds/svla_msgs.h $(GEN)/hal/dds/svla_msgsPubSubTypes.h
endif

# The Cyclone DDS peer of the executive's topics (tests/peers/dds_executive_test.cpp) links the C
# types Cyclone's idlc makes from the same IDL (rules in hal/dds/module.mk). Host only.
ifeq ($(SVLA_DDS),1)
ifeq ($(CROSS),)
$(OBJ)/tests/peers/dds_executive_test.o: | $(GEN)/tests/peers/cyclone/svla_msgs.h
$(TST)/peers/dds_executive_test: $(OBJ)/gen/tests/peers/cyclone/svla_msgs.o
endif
endif
