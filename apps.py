"""Run an application: ``python apps.py app=retrieval|sampling|views checkpoint=... [overrides]``.

See README.md ("Applications"); all logic lives in distinct.apps.
"""

from distinct.apps.cli import main

if __name__ == "__main__":
    main()
