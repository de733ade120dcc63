# svla-bench: Google Benchmark for the harness, oneDNN (s8 matmul) and OpenBLAS (sgemm/sgemv) as the
# peers measured side by side, libgomp to set oneDNN's (OpenMP) thread count.
EXT_LIBS_BENCH += -lbenchmark -ldnnl -lopenblas -lgomp
