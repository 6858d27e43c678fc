# The C core (cobot7_env/csrc, built in place as _c7*.so) carries no types of its own: every name
# is Any to the type checker. Its Python wrappers (model/_core.py and the modules using it) are typed.
from typing import Any

def __getattr__(name: str) -> Any: ...
