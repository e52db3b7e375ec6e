"""Imported first in the runner's fork server: the server dies with the process that started it.

Python's fork server outlives a parent killed with ``kill -9`` (its workers keep it busy)
and would keep the workers and the resource tracker alive with it. The runner sets
``RINGRAIL_FORKSERVER_PARENT`` to its pid before starting the server; when this module is
imported by a direct child of that pid (the server), it asks for SIGKILL on the parent's
death. Imported anywhere else it does nothing.
"""

import os

from ringrail.eval._procs import die_with_parent

if os.environ.get("RINGRAIL_FORKSERVER_PARENT") == str(os.getppid()):
    die_with_parent(os.getppid())
