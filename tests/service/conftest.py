"""The service plans are a session fixture of tests/conftest.py (`service_plans`)."""
