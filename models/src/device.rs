//! Run-time backend selection: every binary takes `--device ndarray|wgpu`.

use std::fmt;
use std::str::FromStr;

use burn::tensor::Device;

/// A burn backend that this build can run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ComputeDevice {
    /// burn's ndarray CPU backend (the default).
    Ndarray,
    /// burn's wgpu backend on the system's default adapter (Mesa lavapipe on machines
    /// without a GPU).
    Wgpu,
}

#[derive(Debug, thiserror::Error)]
pub enum DeviceError {
    #[error("unknown device '{0}': expected one of {1}")]
    Unknown(String, String),
    #[error("device '{0}' is not compiled into this build: rebuild with `--features {0}`")]
    NotCompiled(ComputeDevice),
}

impl ComputeDevice {
    /// The backends compiled into this build, the default first.
    pub fn compiled() -> Vec<ComputeDevice> {
        let mut devices = Vec::new();
        if cfg!(feature = "ndarray") {
            devices.push(ComputeDevice::Ndarray);
        }
        if cfg!(feature = "wgpu") {
            devices.push(ComputeDevice::Wgpu);
        }
        devices
    }

    /// ndarray when it is compiled in, otherwise the first compiled backend.
    pub fn default_compiled() -> ComputeDevice {
        Self::compiled().first().copied().unwrap_or(ComputeDevice::Ndarray)
    }

    pub fn name(self) -> &'static str {
        match self {
            ComputeDevice::Ndarray => "ndarray",
            ComputeDevice::Wgpu => "wgpu",
        }
    }

    /// The burn device for this backend, without autodiff.
    pub fn burn_device(self) -> Result<Device, DeviceError> {
        match self {
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            // burn 0.22 deprecates ndarray for flex; the product targets ndarray.
            ComputeDevice::Ndarray => Ok(Device::ndarray()),
            #[cfg(feature = "wgpu")]
            ComputeDevice::Wgpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[allow(unreachable_patterns)]
            other => Err(DeviceError::NotCompiled(other)),
        }
    }
}

impl ComputeDevice {
    /// The backend a burn device runs on (an autodiff device answers for the one it wraps),
    /// `None` for backends this project does not compile in.
    pub fn of(device: &Device) -> Option<ComputeDevice> {
        use burn::backend::DispatchDevice;
        match device.as_dispatch() {
            #[cfg(feature = "ndarray")]
            DispatchDevice::NdArray(_) => Some(ComputeDevice::Ndarray),
            #[cfg(feature = "wgpu")]
            DispatchDevice::Cube(_) => Some(ComputeDevice::Wgpu),
            DispatchDevice::Autodiff(_) => {
                Self::compiled().into_iter().find(|d| d.burn_device().is_ok_and(|inner| inner.autodiff() == *device))
            }
            #[allow(unreachable_patterns)]
            _ => None,
        }
    }
}

impl fmt::Display for ComputeDevice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ComputeDevice {
    type Err = DeviceError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let device = match s.to_ascii_lowercase().as_str() {
            "ndarray" => ComputeDevice::Ndarray,
            "wgpu" => ComputeDevice::Wgpu,
            _ => {
                let names: Vec<_> = Self::compiled().iter().map(|d| d.name()).collect();
                return Err(DeviceError::Unknown(s.to_string(), names.join(", ")));
            }
        };
        if !Self::compiled().contains(&device) {
            return Err(DeviceError::NotCompiled(device));
        }
        Ok(device)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_compiled_devices_and_rejects_others() {
        for device in ComputeDevice::compiled() {
            assert_eq!(device.name().parse::<ComputeDevice>().unwrap(), device);
        }
        let err = "cuda".parse::<ComputeDevice>().unwrap_err().to_string();
        assert!(err.contains("unknown device 'cuda'"), "{err}");
    }

    #[test]
    fn every_compiled_device_computes() {
        for device in ComputeDevice::compiled() {
            let burn_device = device.burn_device().unwrap();
            let x = burn::Tensor::<1>::from_floats([1.0, 2.0, 3.0], &burn_device);
            let sum: f32 = (x.clone() * x).sum().into_scalar();
            assert!((sum - 14.0).abs() < 1e-5, "{device}: {sum}");
        }
    }
}
