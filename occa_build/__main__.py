from occa_build.cli import main

raise SystemExit(main())
