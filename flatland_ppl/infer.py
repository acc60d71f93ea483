"""``python -m flatland_ppl.infer``: the design card's ``infer.py``, the same as ``flatland infer``.

Run GSPI on a stimulus with a model file, by exact enumeration (``--method enum``, the default) or online
SMC (``--method smc``); ``--help`` lists every option. The command lives in ``flatland_ppl.cli.infer``.
"""

import sys

if __name__ == "__main__":
    from flatland_ppl.cli.infer import main

    sys.exit(main())
