"""Adds SCATMECH's own Mueller-matrix M00 to q_vectors.json (field M00_mueller).

Q_M00 in the file is the generator's (Q_ss + Q_sp + Q_ps + Q_pp) / 2; M00_mueller is element
(0, 0) of SCATMECH's MuellerBRDF for the same model, geometry and unit PSD, normalized like the
Q_ab: M00 / (16 pi^2 cos ti cos ts). Needs pySCATMECH 0.1.10 (pip install pyscatmech); not run
by the tests. Usage: python3 tests/data/m00_mueller.py tests/data/q_vectors.json
"""
import json
import math
import sys

import pySCATMECH.brdf as brdf


def main(path):
    with open(path) as f:
        data = json.load(f)
    model = brdf.BRDF_Model('Microroughness_BRDF_Model')
    model.setParameter('lambda', 1.0)
    model.setParameter('psd', 'Unit_PSD_Function')
    model.setParameter('type', 0)
    for v in data['vectors']:
        model.setParameter('substrate', '(%r,%r)' % (v['n'], v['kappa']))
        ti = math.radians(v['theta_i_deg'])
        # Signed in-plane theta_s < 0 is the backscatter side: SCATMECH azimuth + 180 degrees.
        ts = math.radians(abs(v['theta_s_deg']))
        ps = math.radians(v['phi_s_deg'] + (180.0 if v['theta_s_deg'] < 0 else 0.0))
        m = model.MuellerBRDF(ti, ts, ps)
        jones = model.JonesBRDF(ti, ts, ps)
        norm = 16 * math.pi ** 2 * math.cos(ti) * math.cos(ts)
        # The geometry mapping reproduces the stored Q_ss exactly, so M00 is for the same point.
        assert abs(jones[0][0]) ** 2 / norm == v['Q_ss'], v
        v['M00_mueller'] = m[0][0] / norm
    data['M00_mueller'] = (
        "SCATMECH's MuellerBRDF element (0,0) / (16 pi^2 cos ti cos ts), same model and unit "
        "PSD (tests/data/m00_mueller.py, pySCATMECH %s)" % data['pySCATMECH_version']
    )
    with open(path, 'w') as f:
        f.write(json.dumps(data, indent=1))


if __name__ == '__main__':
    main(sys.argv[1])
