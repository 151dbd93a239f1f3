"""The HTTP service: FastAPI on uvicorn, worker processes, durable jobs (`resolver serve`)."""
