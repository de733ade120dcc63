# hal/dds — Fast DDS 2.9 (Debian libfastrtps-dev, no pkg-config: -lfastrtps -lfastcdr) with the type
# code generated at build time by fastddsgen from hal/dds/svla_msgs.idl into $(GEN)/hal/dds/.
# fastddsgen writes .cxx; the copies are named .cpp so the Makefile's generated-code rule
# ($(OBJ)/gen/%.o, which relaxes -Wunused-parameter for generated files only) compiles them.
#
# SVLA_DDS=0 leaves DDS out (hal/dds, the DDS camera source and their tests), for targets without a
# Fast DDS (the aarch64 cross build gets Debian's arm64 Fast DDS from the sysroot, so it has one).
SVLA_DDS ?= 1

DDS_SRCS       := $(wildcard hal/dds/*.cpp) hal/camera/dds_source.cpp
DDS_TESTS      := $(wildcard tests/hal/dds/*_test.cpp tests/hal/camera/dds_*_test.cpp tests/peers/dds_*_test.cpp tests/fuzz/dds_*_fuzz.cpp)

ifeq ($(SVLA_DDS),1)
DDS_IDL        := hal/dds/svla_msgs.idl
DDS_GEN_DIR    := $(GEN)/hal/dds
DDS_GEN_SRCS   := $(DDS_GEN_DIR)/svla_msgs.cpp $(DDS_GEN_DIR)/svla_msgsPubSubTypes.cpp
DDS_GEN_HDRS   := $(DDS_GEN_DIR)/svla_msgs.h $(DDS_GEN_DIR)/svla_msgsPubSubTypes.h
EXTRA_SRCS_hal += $(DDS_GEN_SRCS)
EXT_LIBS       += -lfastrtps -lfastcdr

$(DDS_GEN_DIR)/.generated: $(DDS_IDL) | $(BUILD)/.deps-ok
	@mkdir -p $(@D)/fastddsgen
	@echo "  GEN     $< (fastddsgen)"
	$(Q)fastddsgen -replace -d $(@D)/fastddsgen $< > $(@D)/fastddsgen.log 2>&1 || { cat $(@D)/fastddsgen.log; exit 1; }
	$(Q)for f in svla_msgs svla_msgsPubSubTypes; do \
	    cp $(@D)/fastddsgen/$$f.h $(@D)/$$f.h && cp $(@D)/fastddsgen/$$f.cxx $(@D)/$$f.cpp; done
	@touch $@
$(DDS_GEN_SRCS) $(DDS_GEN_HDRS): $(DDS_GEN_DIR)/.generated ;

# Everything that includes the generated headers waits for them.
$(patsubst %.cpp,$(OBJ)/%.o,$(DDS_SRCS) $(DDS_TESTS)): | $(DDS_GEN_HDRS)

# The Cyclone DDS peer (tests/peers/dds_cyclone_test.cpp): the same IDL through Cyclone's idlc (C),
# compiled as C and linked into that test alone, with -lddsc (pkg-config CycloneDDS). Peers are
# host-only, like the Makefile's tests/peers.
ifeq ($(CROSS),)
CYCLONE_GEN_DIR := $(GEN)/tests/peers/cyclone
$(CYCLONE_GEN_DIR)/svla_msgs.c $(CYCLONE_GEN_DIR)/svla_msgs.h: $(DDS_IDL) | $(BUILD)/.deps-ok
	@mkdir -p $(@D)
	@echo "  GEN     $< (idlc)"
	$(Q)cd $(@D) && idlc -l c $(CURDIR)/$<
$(OBJ)/gen/tests/peers/cyclone/svla_msgs.o: $(CYCLONE_GEN_DIR)/svla_msgs.c
	@mkdir -p $(@D)
	@echo "  CC      $<"
	$(Q)$(CC) -O2 -Wall -Wextra -Wno-unused-parameter -DDDS_NDEBUG -c $< -o $@
$(OBJ)/tests/peers/dds_cyclone_test.o $(OBJ)/tests/peers/dds_security_test.o: | $(CYCLONE_GEN_DIR)/svla_msgs.h
$(TST)/peers/dds_cyclone_test $(TST)/peers/dds_security_test: $(OBJ)/gen/tests/peers/cyclone/svla_msgs.o
EXT_LIBS_TEST  += -lddsc
endif
else
EXCLUDE_SRCS   += $(DDS_SRCS)
EXCLUDE_TESTS  += $(DDS_TESTS)
endif
