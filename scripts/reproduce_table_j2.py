"""Print our Table J.2 beside the report's (see scara_drake.studies.table_j2)."""

from scara_drake import studies


def main() -> None:
    print(studies.table_j2().format())


if __name__ == "__main__":
    main()
