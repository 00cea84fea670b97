"""Print our Table 4.1 beside the report's (see scara_drake.studies.table_4_1)."""

from scara_drake import studies


def main() -> None:
    print(studies.table_4_1().format())


if __name__ == "__main__":
    main()
