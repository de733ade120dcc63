# tools/tsan/clocklock.cpp is linked into the ThreadSanitizer build's binaries only (Makefile, the
# build/tsan block), never into libsvla_tools.
EXCLUDE_SRCS += tools/tsan/clocklock.cpp
