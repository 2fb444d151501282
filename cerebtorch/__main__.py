from cerebtorch.commands import main

raise SystemExit(main())
