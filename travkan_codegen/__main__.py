"""``python -m travkan_codegen``: the same CLI as the ``travkan-codegen`` console script."""

import sys

from .cli import main

sys.exit(main())
