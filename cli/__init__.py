"""hacaudit's command layer, installed as ``hacaudit_cli``. Parses options, calls the library, prints."""
