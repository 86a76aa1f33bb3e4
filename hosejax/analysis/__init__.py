"""Analysis kernels: closed-form roots, autodiff linear stability, bifurcation events."""
