// svla kernels — <immintrin.h> for the x86 ISA files.
//
// GCC 12's AVX-512 headers build their "undefined" vectors by initialising a variable from itself
// (`__m512 __Y = __Y;`, GCC bug 105593), and -Wuninitialized then fires at every inlined intrinsic
// that uses one (reduce_add, permutexvar, min/max, …). Those values are never read. The warning is
// switched off for the ISA files that include this header, and only there.
#pragma once

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif

#include <immintrin.h>
