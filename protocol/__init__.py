"""The bus contract every ltl-fleet process shares: key expressions, message types and their
codec, scenario files, clocks and Zenoh sessions. Imports nothing else of ltl-fleet."""
