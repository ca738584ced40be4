"""``python -m fxts_kernels``: compile the kernels into the on-disk cache unless it holds them (``make setup``)."""

from fxts_kernels.jit import main

raise SystemExit(main())
