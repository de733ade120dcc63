# svla-keysteps (tools/keysteps/): zlib for .npz members; the extraction rules must not be contracted
# into fused multiply-adds (their float32/float64 rounding is part of the reference's results).
EXT_LIBS += -lz
CXXFLAGS_tools_keysteps_extract := -ffp-contract=off
CXXFLAGS_tools_keysteps_pipeline := -ffp-contract=off
CXXFLAGS_tools_keysteps_pyformat := -ffp-contract=off
