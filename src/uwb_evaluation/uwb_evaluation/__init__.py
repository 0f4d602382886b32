"""System evaluation of the UWB TDOA stack: runs judged against truth and the placement bound."""
