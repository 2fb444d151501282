from cerebtorch.cli import main

raise SystemExit(main())
