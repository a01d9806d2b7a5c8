"""Plants other than the MuJoCo table (the dissertation's linear models)."""

from .transfer_function import TransferFunctionPlant

__all__ = ["TransferFunctionPlant"]
