"""`python -m metro_ato ...`."""
from metro_ato.cli.main import main

raise SystemExit(main())
