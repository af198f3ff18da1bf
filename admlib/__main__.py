import sys

try:
    from .cli import main
    sys.exit(main())
except KeyboardInterrupt:        # Ctrl-C while the modules load: one line, as in main()
    print("interrupted", file=sys.stderr)
    sys.exit(130)
