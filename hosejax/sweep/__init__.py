"""The sweep engine: YAML config -> grid -> sharded, vmapped kernels -> streamed HDF5."""
