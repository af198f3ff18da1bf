import os
import sys

try:
    from .cli import main
    rc = main()
except KeyboardInterrupt:        # Ctrl-C while the modules load: one line, as in main()
    print("interrupted", file=sys.stderr)
    rc = 130
if rc == 130:
    # interrupted: every file is already whole (atomic writes) and the workers ended, so
    # leave at once rather than wait in the exit handlers for half-stopped pool threads
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(130)
sys.exit(rc)
