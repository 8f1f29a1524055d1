"""Make ``tests/reference.py`` importable as ``reference`` from every test file.

The checkout's root is not added: the package comes from its install (``make test`` installs
it), and ``test_install.py`` checks a wheel installed away from the checkout.
"""

import os
import sys

_HERE = os.path.dirname(os.path.abspath(__file__))
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
