"""Sea-Bird .cnv casts (usblkit.profiles.read_cnv) and ``usblkit profile show``.

Test vectors: verbatim lines of two public Sea-Bird files, the test data of python-ctd
(github.com/pyoceans/python-ctd, BSD-3-Clause, tests/data/): ``press-pass-prDE.cnv`` (an
SBE 19plus cast: pressure prDE, temperature tv290C, conductivity in mS/cm, no salinity, no
position; its header, its first 38 scans at the surface and scans 760-830 around the bottom of
the cast) and ``CTD_with_sigma_e00.cnv`` (an SBE 9 cast binned by Sea-Bird's software: ITS-68
temperature, salinity, the NMEA position; its header and first 7 bins). Expected values come
from an independent reading of the same lines here (plain splitting, loops) and gsw called
directly, never from a file usblkit wrote.
"""

from __future__ import annotations

import json
import math

import gsw
import numpy as np
import pytest
from numpy.testing import assert_allclose
from typer.testing import CliRunner

from usblkit import profiles

SBE19 = """* Sea-Bird SBE19plus  Data File:
# nquan = 8
# name 0 = scan: Scan Count
# name 1 = tv290C: Temperature [ITS-90, deg C]
# name 2 = c0mS/cm: Conductivity [mS/cm]
# name 3 = prDE: Pressure, Strain Gauge [db]
# name 4 = sbeox0ML/L: Oxygen, SBE 43 [ml/l]
# name 5 = turbWETntu0: Turbidity, WET Labs ECO [NTU]
# name 6 = flECO-AFL: Fluorescence, WET Labs ECO-AFL/FL [mg/m^3]
# name 7 = flag:  0.000e+00
# bad_flag = -9.990e-29
# file_type = ascii
*END*
          1    21.5897   0.003034      0.153     6.0707    -5.4829    -0.1629  0.000e+00
          2    21.5899   0.002978      0.153     6.0748    -5.6230    -0.1588  0.000e+00
          3    21.5904   0.003034      0.153     6.0703    -5.3428    -0.1305  0.000e+00
          4    21.5905   0.003034      0.153     6.0786    -5.4206    -0.1507  0.000e+00
          5    21.5908   0.002978      0.149     6.0714    -5.4829    -0.1831  0.000e+00
          6    21.5910   0.003006      0.149     6.0737    -5.4829    -0.1548  0.000e+00
          7    21.5913   0.002951      0.153     6.0747    -5.4985    -0.1346  0.000e+00
          8    21.5915   0.002923      0.149     6.0763    -5.5296    -0.1588  0.000e+00
          9    21.5917   0.002951      0.153     6.0719    -5.3428    -0.1871  0.000e+00
         10    21.5921   0.002951      0.149     6.0723    -5.5452    -0.1507  0.000e+00
         11    21.5924   0.002867      0.149     6.0722    -5.5452    -0.1305  0.000e+00
         12    21.5927   0.002895      0.150     6.0669    -5.6074    -0.1426  0.000e+00
         13    21.5931   0.002895      0.148     6.0740    -5.4673    -0.1467  0.000e+00
         14    21.5934   0.002867      0.144     6.0751    -5.5140    -0.1426  0.000e+00
         15    21.5937   0.002840      0.148     6.0729    -5.5607    -0.1426  0.000e+00
         16    21.5941   0.002840      0.148     6.0708    -5.4829    -0.1548  0.000e+00
         17    21.5943   0.002867      0.150     6.0756    -5.5918    -0.1790  0.000e+00
         18    21.5945   0.002840      0.148     6.0730    -5.5763    -0.1346  0.000e+00
         19    21.5950   0.002534      0.144     6.0713    -5.5140    -0.1548  0.000e+00
         20    21.5950   0.002812      0.146     6.0701    -5.4829    -0.1467  0.000e+00
         21    21.5954   0.002784      0.150     6.0718    -5.5296    -0.1507  0.000e+00
         22    21.5958   0.002784      0.150     6.0714    -4.7514    -0.1629  0.000e+00
         23    21.5962   0.002812      0.146     6.0719    -4.8136    -0.1467  0.000e+00
         24    21.5967   0.002784      0.150     6.0732    -4.6891    -0.1224  0.000e+00
         25    21.5969   0.002784      0.145     6.0737    -4.7825    -0.1305  0.000e+00
         26    21.5974   0.002812      0.148     6.0725    -4.6580     0.5286  0.000e+00
         27    21.5978   0.002784      0.148     6.0713    -4.7202     0.5124  0.000e+00
         28    21.5982   0.002812      0.146     6.0728    -4.6736     0.4801  0.000e+00
         29    21.5984   0.002784      0.145     6.0709    -4.7202     0.4882  0.000e+00
         30    21.5989   0.002784      0.146     6.0732    -3.7708     0.2051  0.000e+00
         31    21.5990   0.002812      0.146     6.0741    -3.7708     0.2092  0.000e+00
         32    21.5993   0.002784      0.145     6.0726    -3.8020     0.1647  0.000e+00
         33    21.5997   0.002840      0.145     6.0737    -3.7086     0.1728  0.000e+00
         34    21.5999   0.002978      0.147     6.0755    -3.7397     0.1808  0.000e+00
         35    21.6001   0.002951      0.147     6.0732    -6.5257    -0.5834  0.000e+00
         36    21.6003   0.003034      0.145     6.0740    -6.4946    -0.5996  0.000e+00
         37    21.6006   0.003090      0.147     6.0705    -6.3545    -0.5915  0.000e+00
         38    21.6009   0.003090      0.149     6.0692    -6.5413    -0.5794  0.000e+00
        760    15.2993  39.032600     13.227     5.4074    -5.4051     1.3697  0.000e+00
        761    15.2965  39.035603     13.256     5.4006    -5.6852     1.3818  0.000e+00
        762    15.2953  39.036228     13.299     5.4029    -5.7631     1.3656  0.000e+00
        763    15.2950  39.037417     13.340     5.4056    -5.7475     1.3859  0.000e+00
        764    15.2945  39.038793     13.383     5.4095    -5.7475     1.3697  0.000e+00
        765    15.2936  39.042297     13.425     5.4119    -5.4829     1.3818  0.000e+00
        766    15.2912  39.046863     13.467     5.4122    -5.4985     1.3980  0.000e+00
        767    15.2880  39.050555     13.509     5.4072    -5.5452     1.3737  0.000e+00
        768    15.2845  39.058438     13.551     5.3989    -5.5140     1.3859  0.000e+00
        769    15.2806  39.064195     13.591     5.3947    -5.5140     1.3414  0.000e+00
        770    15.2745  39.065823     13.630     5.3891    -5.8097     1.4506  0.000e+00
        771    15.2668  39.065448     13.674     5.3903    -5.7475     1.4789  0.000e+00
        772    15.2549  39.063510     13.710     5.3905    -5.7475     1.4546  0.000e+00
        773    15.2382  39.067392     13.754     5.3906    -5.6697     1.4465  0.000e+00
        774    15.2197  39.067895     13.796     5.3947    -5.4829     1.5678  0.000e+00
        775    15.2043  39.066020     13.840     5.3898    -5.4206     1.5921  0.000e+00
        776    15.1920  39.062142     13.876     5.3832    -5.4829     1.5799  0.000e+00
        777    15.1779  39.056326     13.917     5.3719    -5.5763     1.5719  0.000e+00
        778    15.1618  39.054264     13.953     5.3618    -5.4829     1.8226  0.000e+00
        779    15.1486  39.053390     13.991     5.3503    -5.4206     1.8185  0.000e+00
        780    15.1392  39.053579     14.031     5.3449    -5.5452     1.8226  0.000e+00
        781    15.1332  39.052453     14.070     5.3400    -5.5452     1.8428  0.000e+00
        782    15.1280  39.051078     14.106     5.3447    -5.6852     1.5072  0.000e+00
        783    15.1230  39.050578     14.144     5.3500    -5.7164     1.5072  0.000e+00
        784    15.1178  39.049453     14.185     5.3566    -5.7475     1.5072  0.000e+00
        785    15.1108  39.048078     14.219     5.3662    -5.7008     1.5193  0.000e+00
        786    15.1018  39.046453     14.252     5.3744    -5.7631     1.5031  0.000e+00
        787    15.0937  39.045703     14.290     5.3806    -5.7164     1.5557  0.000e+00
        788    15.0872  39.044140     14.327     5.3805    -5.7164     1.5759  0.000e+00
        789    15.0795  39.042765     14.360     5.3768    -5.7164     1.5759  0.000e+00
        790    15.0719  39.040890     14.398     5.3687    -5.7164     1.5880  0.000e+00
        791    15.0654  39.039077     14.436     5.3628    -5.4518     1.6891  0.000e+00
        792    15.0576  39.037264     14.471     5.3512    -5.5140     1.7174  0.000e+00
        793    15.0493  39.035138     14.508     5.3431    -5.4829     1.6891  0.000e+00
        794    15.0436  39.035139     14.540     5.3348    -5.5763     1.7053  0.000e+00
        795    15.0398  39.033639     14.579     5.3324    -5.4206     1.8185  0.000e+00
        796    15.0376  39.035390     14.619     5.3283    -5.5140     1.8549  0.000e+00
        797    15.0337  39.034703     14.653     5.3255    -5.5763     1.8185  0.000e+00
        798    15.0278  39.034454     14.688     5.3249    -5.4518     1.8266  0.000e+00
        799    15.0225  39.034955     14.724     5.3267    -5.5140     1.7013  0.000e+00
        800    15.0164  39.035394     14.761     5.3323    -5.5452     1.6932  0.000e+00
        801    15.0097  39.033331     14.805     5.3378    -5.5763     1.6810  0.000e+00
        802    15.0003  39.032394     14.843     5.3447    -5.5452     1.7093  0.000e+00
        803    14.9910  39.031207     14.881     5.3489    -5.5452     1.6891  0.000e+00
        804    14.9840  39.030082     14.922     5.3485    -5.5452     1.7700  0.000e+00
        805    14.9793  39.030771     14.953     5.3538    -5.5607     1.7579  0.000e+00
        806    14.9772  39.030583     14.971     5.3466    -5.4051     1.7943  0.000e+00
        807    14.9758  39.031021     14.973     5.3420    -5.6385     1.7983  0.000e+00
        808    14.9760  39.034274     14.975     5.3360    -5.5140     1.8954  0.000e+00
        809    14.9783  39.035837     14.973     5.3352    -5.4673     1.8913  0.000e+00
        810    14.9817  39.036525     14.973     5.3315    -5.4829     1.8994  0.000e+00
        811    14.9850  39.037025     14.973     5.3356    -5.5763     1.9075  0.000e+00
        812    14.9878  39.040715     14.969     5.3378    -5.5140     1.8751  0.000e+00
        813    14.9918  39.049722     14.973     5.3406    -5.5140     1.9075  0.000e+00
        814    15.0016  39.052911     14.973     5.3446    -5.5140     1.9075  0.000e+00
        815    15.0123  39.050595     14.973     5.3507    -5.5763     1.8994  0.000e+00
        816    15.0194  39.052909     14.971     5.3455    -5.3739     1.8994  0.000e+00
        817    15.0252  39.052220     14.975     5.3390    -5.4362     1.8994  0.000e+00
        818    15.0272  39.050844     14.973     5.3439    -5.5452     1.8954  0.000e+00
        819    15.0271  39.051532     14.971     5.3401    -5.5452     1.8792  0.000e+00
        820    15.0295  39.054847     14.967     5.3431    -5.6385     1.8711  0.000e+00
        821    15.0352  39.055910     14.975     5.3442    -5.4673     1.8994  0.000e+00
        822    15.0400  39.056848     14.973     5.3457    -5.4829     1.8711  0.000e+00
        823    15.0435  39.058474     14.973     5.3465    -5.5140     1.8994  0.000e+00
        824    15.0444  39.061477     14.969     5.3491    -5.4362     1.8913  0.000e+00
        825    15.0492  39.064667     14.973     5.3499    -5.5296     1.8387  0.000e+00
        826    15.0565  39.066543     14.973     5.3419    -5.4829     1.8226  0.000e+00
        827    15.0655  39.069546     14.973     5.3402    -5.5140     1.8387  0.000e+00
        828    15.0756  39.072298     14.974     5.3362    -5.5140     1.8307  0.000e+00
        829    15.0825  39.070920     14.971     5.3321    -5.1094     1.8307  0.000e+00
        830    15.0846  39.072046     14.973     5.3318    -5.2183     1.8347  0.000e+00
"""

SBE9_BINNED = """* Sea-Bird SBE 9 Data File:
* NMEA Latitude = 39 16.23 N
* NMEA Longitude = 150 06.34 W
# nquan = 22
# name 0 = scan: Scan Count
# name 1 = prDM: Pressure, Digiquartz [db]
# name 2 = t068C: Temperature [ITS-68, deg C]
# name 3 = c0S/m: Conductivity [S/m]
# name 4 = sbeox0Mm/Kg: Oxygen, SBE 43 [umol/Kg]
# name 5 = flECO-AFL: Fluorescence, WET Labs ECO-AFL/FL [mg/m^3]
# name 6 = CStarAt0: Beam Attenuation, WET Labs C-Star [1/m]
# name 7 = nbf: Bottles Fired
# name 8 = sal00: Salinity, Practical [PSU]
# name 9 = sigma-é00: Density [sigma-theta, Kg/m^3]
# name 10 = potemp090C: Potential Temperature [ITS-90, deg C]
# name 11 = scan: Scan Count
# name 12 = t168C: Temperature, 2 [ITS-68, deg C]
# name 13 = c1S/m: Conductivity, 2 [S/m]
# name 14 = sbeox1Mm/Kg: Oxygen, SBE 43, 2 [umol/Kg]
# name 15 = flSP: Fluorescence, Seapoint
# name 16 = sal11: Salinity, Practical, 2 [PSU]
# name 17 = sigma-é11: Density, 2 [sigma-theta, Kg/m^3]
# name 18 = potemp168C: Potential Temperature, 2 [ITS-68, deg C]
# name 19 = par: PAR/Irradiance, Biospherical/Licor
# name 20 = nbin: number of scans per bin
# name 21 = flag: flag
# bad_flag = -9.990e-29
# file_type = ascii
*END*
       6256      2.000    19.7225   4.575058    214.015     0.0988     0.2238          0    33.4538    23.6564    19.7174       6256    19.7238   4.575426    221.661 1.1076e-01    33.4556    23.6572    19.7235 2.5042e+00         13 0.0000e+00
       6322      3.000    19.7342   4.576388    213.840     0.0948     0.2076          0    33.4550    23.6542    19.7290       6322    19.7331   4.576477    221.840 1.1374e-01    33.4566    23.6557    19.7326 1.9808e+00         42 0.0000e+00
       6403      4.000    19.7351   4.576534    214.138     0.0931     0.0886          0    33.4552    23.6542    19.7297       6403    19.7341   4.576634    221.783 1.1597e-01    33.4568    23.6557    19.7334 1.9420e+00         29 0.0000e+00
       6529      5.000    19.7352   4.576578    214.276     0.0980     0.0778          0    33.4551    23.6541    19.7296       6529    19.7342   4.576675    221.432 1.1629e-01    33.4566    23.6556    19.7333 1.5998e+00         40 0.0000e+00
       6587      6.000    19.7344   4.576528    214.292     0.0937     0.0770          0    33.4550    23.6542    19.7286       6587    19.7340   4.576672    221.991 1.1295e-01    33.4566    23.6556    19.7329 1.2818e+00         36 0.0000e+00
       6645      7.000    19.7313   4.576199    213.004     0.0927     0.0773          0    33.4544    23.6547    19.7253       6645    19.7273   4.575956    221.860 1.1547e-01    33.4557    23.6575    19.7261 1.2019e+00         33 0.0000e+00
       6702      8.000    19.7368   4.576859    214.780     0.0985     0.0763          0    33.4552    23.6538    19.7307       6702    19.7325   4.576446    221.521 1.2121e-01    33.4558    23.6553    19.7310 1.0085e+00         14 0.0000e+00
"""


def _rows(text: str) -> np.ndarray:
    body = text.split("*END*", 1)[1].split("\n")
    return np.array([[float(v) for v in ln.split()] for ln in body if ln.strip()])


def test_sbe19_downcast_reversals_bins_and_salinity_from_conductivity() -> None:
    cast = profiles.read_cnv(SBE19, source="sbe19", latitude=39.27, longitude=-150.1)
    data = _rows(SBE19)
    t, c_ms, p = data[:, 1], data[:, 2], data[:, 3]
    # the downcast: up to the first deepest scan; then only scans deeper than all before
    deepest = int(np.argmax(p))
    kept, seen = [], -math.inf
    for k in range(deepest + 1):
        if p[k] > seen:
            kept.append(k)
        seen = max(seen, p[k])
    bins: dict[int, list[int]] = {}
    for k in kept:
        bins.setdefault(int(p[k] // 1.0), []).append(k)
    sp_scan = gsw.SP_from_C(c_ms, t, p)  # PSS-78 per scan, then averaged per bin
    pb = np.array([p[v].mean() for v in bins.values()])
    tb = np.array([t[v].mean() for v in bins.values()])
    sb = np.array([sp_scan[v].mean() for v in bins.values()])
    sa = gsw.SA_from_SP(sb, pb, -150.1, 39.27)
    c = gsw.sound_speed(sa, gsw.CT_from_t(sa, tb, pb), pb)
    prof = cast.profile
    assert prof.depth[0] == 0.0  # a node at the surface with the first bin's speed
    assert_allclose(prof.depth[1:], -gsw.z_from_p(pb, 39.27), rtol=1e-14)
    assert_allclose(prof.speed[1:], c, rtol=1e-14)
    assert cast.salinity_from_conductivity
    assert cast.columns == {"pressure": "prDE", "temperature": "tv290C",
                            "conductivity": "c0mS/cm"}  # fmt: skip
    assert cast.scans == 38 + 71
    assert cast.downcast_scans == deepest + 1
    assert cast.reversals == deepest + 1 - len(kept) > 10
    assert cast.bins == len(bins) == 3  # 0, 13 and 14 dbar
    assert cast.reversals_in_file == int(np.sum(np.diff(p) < 0))
    assert cast.position_source == "given"


def test_sbe9_binned_position_from_nmea_its68_and_salinity_column() -> None:
    cast = profiles.read_cnv(SBE9_BINNED, source="sbe9", bin_size_dbar=0.0)
    assert_allclose(cast.latitude, 39 + 16.23 / 60, rtol=1e-15)  # "39 16.23 N"
    assert_allclose(cast.longitude, -(150 + 6.34 / 60), rtol=1e-15)  # "150 06.34 W"
    assert cast.position_source == "NMEA header"
    data = _rows(SBE9_BINNED)
    p, t68, sal = data[:, 1], data[:, 2], data[:, 8]
    t90 = t68 / 1.00024
    sa = gsw.SA_from_SP(sal, p, cast.longitude, cast.latitude)
    c = gsw.sound_speed(sa, gsw.CT_from_t(sa, t90, p), p)
    assert_allclose(cast.profile.speed[1:], c, rtol=1e-14)
    assert cast.columns["temperature"] == "t068C (to ITS-90)"
    assert cast.columns["salinity"] == "sal00"
    assert not cast.salinity_from_conductivity
    assert cast.bins == 0
    assert cast.reversals == 0


def test_load_profile_dispatches_cnv_and_keeps_the_csv_layouts(tmp_path) -> None:  # type: ignore[no-untyped-def]
    f = tmp_path / "cast.cnv"
    f.write_bytes(SBE9_BINNED.replace("sigma-\u00e900", "sigma-\xe900").encode("latin-1"))
    prof = profiles.load_profile(str(f))
    assert prof.name == "cast"
    assert prof.depth.size == 8
    table = tmp_path / "t.csv"
    table.write_text("depth_m,speed_m_s\n0,1500\n100,1490\n", encoding="utf-8")
    assert profiles.load_profile(str(table)).speed.tolist() == [1500.0, 1490.0]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (SBE19.replace("*END*", "*NOT END*"), "no '[*]END[*]' line ends the header"),
        (
            SBE19.replace("# file_type = ascii", "# file_type = binary"),
            "file_type = binary [(]only ascii files are read[)]",
        ),
        (SBE19, "no position: no '[*] NMEA Latitude/Longitude' header lines"),
        (SBE19.replace("prDE:", "xxDE:"), "no pressure column"),
        (SBE19.replace("c0mS/cm:", "c9xx:"), "no salinity [(]sal00[)] nor conductivity"),
        (SBE19.replace("    14.9758  ", "    14.97x8  ", 1), r"line \d+: expected 8 numbers"),
    ],
)
def test_bad_cnv_files_one_line(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as err:
        profiles.read_cnv(text, source="cast.cnv")
    assert "\n" not in str(err.value)
    assert str(err.value).startswith("cast.cnv: ")


def test_typed_header_position() -> None:
    typed = SBE19.replace("# nquan", "** Latitude: 39 16.23 N\n** Longitude: 150 06.34 W\n# nquan")
    cast = profiles.read_cnv(typed)
    assert_allclose([cast.latitude, cast.longitude], [39 + 16.23 / 60, -(150 + 6.34 / 60)])


def test_profile_show_prints_and_plots(tmp_path) -> None:  # type: ignore[no-untyped-def]
    from usblkit.cli import app, install

    install()
    f = tmp_path / "cast.cnv"
    f.write_text(SBE9_BINNED, encoding="utf-8")
    runner = CliRunner()
    res = runner.invoke(app, ["profile", "show", str(f), "--plot", str(tmp_path / "c.png")])
    assert res.exit_code == 0, res.output
    assert "NMEA header" in res.output
    assert "sal00" in res.output
    assert (tmp_path / "c.png").stat().st_size > 1000
    res = runner.invoke(app, ["profile", "show", str(f), "--format", "json"])
    data = json.loads(res.output)
    assert data["read"]["layout"].startswith("cnv")
    assert len(data["depth_m"]) == 8
    bad = tmp_path / "bad.cnv"
    bad.write_text(SBE19, encoding="utf-8")
    res = runner.invoke(app, ["profile", "show", str(bad)])
    assert res.exit_code == 2
