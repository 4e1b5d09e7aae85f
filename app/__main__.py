"""`python -m app` starts the browser lab; `python -m app --headless ...` runs one experiment."""

import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--headless" in argv:
        argv.remove("--headless")
        from app.headless import main as headless_main

        return headless_main(argv)
    from app.lab import main as lab_main

    return lab_main(argv)


if __name__ == "__main__":
    sys.exit(main())
